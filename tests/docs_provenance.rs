//! What a reader is shown says what chrono is and what was measured, not where it was made: no
//! document names a path of the machine it was written on (this checkout, the temporary
//! directory, the home directory), which holds nothing a reader has. The paths are this
//! machine's own, found at run time, so the check follows the machine it runs on.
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

/// This machine's own directories, each with a trailing `/`: the checkout, the temporary
/// directory and the home directory (when set and not `/`).
fn machine_paths() -> Vec<String> {
    let mut dirs = vec![root().canonicalize().expect("the checkout"), std::env::temp_dir()];
    dirs.extend(std::env::var_os("HOME").map(PathBuf::from));
    let mut out: Vec<String> = dirs
        .iter()
        .map(|d| format!("{}/", d.display().to_string().trim_end_matches('/')))
        .filter(|d| d.len() > 1)
        .collect();
    out.sort();
    out.dedup();
    out
}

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
    let paths = machine_paths();
    let needles: Vec<&str> = paths.iter().map(String::as_str).collect();
    let found = hits(&needles);
    assert!(found.is_empty(), "this machine's paths in the documents:\n{}", found.join("\n"));
}

#[test]
fn the_documents_are_found() {
    let docs = documents();
    assert!(docs.len() > 50, "only {} documents found: the walk is broken", docs.len());
    assert!(docs.iter().any(|d| d.ends_with("docs/RESULTS.md")));
    assert!(machine_paths().len() >= 2, "the checkout's and the temporary directory's paths: {:?}", machine_paths());
}
