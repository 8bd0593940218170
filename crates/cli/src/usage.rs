//! A bad argument or config value: the binary exits with code 2 (usage) for these.

/// An argument or config value that is not allowed; the message names it and what is allowed.
#[derive(Debug)]
pub struct Usage(pub String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Turn a library validation error about argument `arg` into a usage error naming `--arg`.
pub fn arg_error(arg: &str, e: impl std::fmt::Display) -> anyhow::Error {
    let msg = e.to_string();
    // Library errors read "name = value: allowed"; name the command-line flag instead.
    let msg = match msg.split_once(" = ") {
        Some((_, rest)) => format!("--{arg} {rest}"),
        None => format!("--{arg}: {msg}"),
    };
    Usage(msg).into()
}
