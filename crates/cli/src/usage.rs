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

/// A checkpoint the user named with `flag` (`--checkpoint`, `--policy`) that does not load: a
/// wrong, corrupt or non-finite file is theirs to replace (exit 2); a failed read is I/O (1).
/// The library's message already names the file ("checkpoint PATH: ..."): the flag replaces
/// the word instead of repeating the path.
pub fn checkpoint_error(flag: &str, e: chrono_maddpg::Error) -> anyhow::Error {
    let msg = e.to_string();
    let msg = match msg.strip_prefix("checkpoint ") {
        Some(rest) => format!("{flag} {rest}"),
        None => format!("{flag}: {msg}"),
    };
    match e {
        chrono_maddpg::Error::CheckpointIo { .. } | chrono_maddpg::Error::Candle(_) => anyhow::anyhow!(msg),
        _ => Usage(msg).into(),
    }
}
