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

/// The commands of a shipped TOML's header: its leading comment lines indented as commands
/// (`#   chrono ...`), with optional arguments (`[--seed N]`) left out.
fn header_commands(toml: &str) -> Vec<String> {
    let block: String = toml
        .lines()
        .take_while(|l| l.starts_with('#'))
        .filter_map(|l| l.strip_prefix("#   "))
        .map(|l| {
            let mut out = String::new();
            let mut depth = 0;
            for c in l.chars() {
                match c {
                    '[' => depth += 1,
                    ']' => depth -= 1,
                    _ if depth == 0 => out.push(c),
                    _ => {}
                }
            }
            out + "\n"
        })
        .collect();
    commands(&format!("```\n{block}```\n"))
}

#[test]
fn every_config_header_command_parses_and_names_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = 0;
    for dir in ["configs", "experiments"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = e.unwrap().path();
            if path.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let name = format!("{dir}/{}", path.file_name().unwrap().to_string_lossy());
            let cmds = header_commands(&std::fs::read_to_string(&path).unwrap());
            assert!(!cmds.is_empty(), "{name}: its header gives no command");
            for cmd in cmds {
                let args: Vec<&str> = cmd.split_whitespace().collect();
                if let Err(e) = Cli::try_parse_from(std::iter::once("chrono").chain(args.iter().copied())) {
                    panic!("{name}: `chrono {cmd}` does not parse:\n{e}");
                }
                for w in args.windows(2).filter(|w| w[0] == "--config") {
                    assert!(root.join(w[1]).is_file(), "{name}: `chrono {cmd}`: {} does not exist", w[1]);
                }
                assert!(!args.contains(&"--config") || cmd.contains(&name), "{name}: `chrono {cmd}` runs another file");
            }
            files += 1;
        }
    }
    assert!(files >= 30, "only {files} shipped TOML files found");
}

#[test]
fn header_commands_are_the_indented_comment_lines_without_optional_arguments() {
    let toml = "# What it is.\n#   chrono train --config a.toml [--seed N] && chrono eval --task 5   # note\n\
                #     (not a command)\n# chrono tasks (prose)\n\n[run]\n#   chrono tasks\n";
    assert_eq!(header_commands(toml), ["train --config a.toml", "eval --task 5"]);
}
