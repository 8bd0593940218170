//! What a reader is shown says what chrono is and what was measured, not where or by whom it was
//! made: no document names a machine's own paths (a checkout, a home or a temporary directory
//! holds nothing a reader has), and none tells of the machine's other users instead of its CPU
//! and load.
//!
//! The documents: README.md, CHANGELOG.md, crates/python/README.md, every file under docs/
//! (pages and the committed tables and figures' text), and the comments of configs/ and
//! experiments/.
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every text file under `dir` (markdown, text, CSV, TOML, SVG), recursively.
fn texts(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap_or_else(|e| panic!("read {}: {e}", dir.display())) {
        let path = entry.unwrap_or_else(|e| panic!("read {}: {e}", dir.display())).path();
        if path.is_dir() {
            texts(&path, out);
        } else if path.extension().is_some_and(|x| ["md", "txt", "csv", "toml", "svg"].iter().any(|t| x == *t)) {
            out.push(path);
        }
    }
}

fn documents() -> Vec<PathBuf> {
    let root = root();
    let mut docs: Vec<PathBuf> =
        ["README.md", "CHANGELOG.md", "crates/python/README.md"].iter().map(|d| root.join(d)).collect();
    for dir in ["docs", "configs", "experiments"] {
        texts(&root.join(dir), &mut docs);
    }
    docs.sort();
    docs
}

/// Path prefixes that belong to one machine, not to the repository.
const MACHINE_PATHS: &[&str] = &["/work/", "/tmp/", "/home/", "/root/", "/Users/", "/private/var/"];

/// Phrases that tell of who else used the machine instead of naming its CPU and load.
const OTHERS: &[&str] = &[
    "shared machine",
    "shared with four",
    "other engineers",
    "the lead's",
    "later the same day",
    "not kept in the repository",
];

/// `(file:line, what)` of every hit of `needles` (case-insensitive) in the documents.
fn hits(needles: &[&str]) -> Vec<String> {
    let root = root();
    let mut found = Vec::new();
    for doc in documents() {
        let text = fs::read_to_string(&doc).unwrap_or_else(|e| panic!("read {}: {e}", doc.display()));
        let rel = doc.strip_prefix(&root).unwrap_or(&doc).display().to_string();
        for (i, line) in text.lines().enumerate() {
            let lower = line.to_lowercase();
            for n in needles {
                if lower.contains(&n.to_lowercase()) {
                    found.push(format!("{rel}:{}: {n:?} in {line:?}", i + 1));
                }
            }
        }
    }
    found
}

#[test]
fn no_document_names_a_machines_own_paths() {
    let found = hits(MACHINE_PATHS);
    assert!(found.is_empty(), "machine paths in the documents:\n{}", found.join("\n"));
}

#[test]
fn no_document_tells_of_the_machines_other_users() {
    let found = hits(OTHERS);
    assert!(found.is_empty(), "say the CPU and the load instead:\n{}", found.join("\n"));
}

#[test]
fn the_documents_are_found() {
    let docs = documents();
    assert!(docs.len() > 50, "only {} documents found: the walk is broken", docs.len());
    assert!(docs.iter().any(|d| d.ends_with("docs/RESULTS.md")));
}
