//! Every `chrono` command written in the README and the results pages parses with the binary's
//! own argument parser, and every config file it names exists: a renamed flag or a moved preset
//! fails here, not in a newcomer's terminal.
use std::path::Path;

use clap::Parser;

use crate::Cli;

/// The documents whose commands a reader copies.
const DOCS: &[&str] = &["README.md", "docs/RESULTS.md"];

/// The `chrono` invocations of a markdown text: lines of code blocks and inline code spans that
/// start with `chrono`, `target/release/chrono` or `cargo run --release -p chrono-cli --` (inline
/// spans only when they carry a flag),
/// with `\` continuations joined, `# comments` dropped and `&&` chains split.
fn commands(text: &str) -> Vec<String> {
    let mut lines = Vec::new();
    let mut in_block = false;
    let mut pending = String::new();
    for raw in text.lines() {
        if raw.trim_start().starts_with("```") {
            in_block = !in_block;
            continue;
        }
        if in_block {
            let line = raw.split(" #").next().unwrap_or("").trim();
            if let Some(head) = line.strip_suffix('\\') {
                pending.push_str(head);
                pending.push(' ');
                continue;
            }
            lines.push(format!("{pending}{line}"));
            pending.clear();
        } else {
            // An inline span with a flag is a command; one without (`chrono eval`) names one.
            lines.extend(raw.split('`').skip(1).step_by(2).filter(|c| c.contains(" --")).map(str::to_string));
        }
    }
    let prefixes = ["cargo run --release -p chrono-cli -- ", "target/release/chrono ", "chrono "];
    lines
        .iter()
        .flat_map(|l| l.split("&&"))
        .filter_map(|part| {
            let part = part.trim();
            let rest = prefixes.iter().find_map(|p| part.strip_prefix(p))?;
            Some(rest.split_whitespace().collect::<Vec<_>>().join(" "))
        })
        .collect()
}

#[test]
fn every_documented_command_parses_and_names_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut seen = 0;
    for doc in DOCS {
        let text = std::fs::read_to_string(root.join(doc)).unwrap();
        for cmd in commands(&text) {
            let args: Vec<&str> = cmd.split_whitespace().collect();
            if let Err(e) = Cli::try_parse_from(std::iter::once("chrono").chain(args.iter().copied())) {
                panic!("{doc}: `chrono {cmd}` does not parse:\n{e}");
            }
            for w in args.windows(2).filter(|w| w[0] == "--config") {
                assert!(root.join(w[1]).is_file(), "{doc}: `chrono {cmd}`: {} does not exist", w[1]);
            }
            seen += 1;
        }
    }
    assert!(seen >= 15, "only {seen} documented commands found: the extraction is broken");
}

#[test]
fn commands_are_extracted_from_blocks_and_spans() {
    let md = "run `chrono eval` or `chrono tasks --help` then\n```sh\nchrono train --config a.toml \\\n   --seed 2 # note\ncargo run --release -p chrono-cli -- tasks && target/release/chrono eval --task 5\n```\n";
    assert_eq!(commands(md), ["tasks --help", "train --config a.toml --seed 2", "tasks", "eval --task 5"]);
}
