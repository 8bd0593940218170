//! The README's and RESULTS.md's tables retype figures measured elsewhere; each must still be
//! there. Every decimal number in a table of a `## ` section of either appears in a page that
//! section links to, or in a page one of those links to (the study pages and the generated
//! tables under docs/figures/): a re-measured table that is not carried over, or a mistyped
//! figure, fails here.
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The decimal numbers (`-23.16`, `0.56`) of `text`, as written.
fn decimals(text: &str) -> Vec<String> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let start = i;
        if b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit() {
            i += 1;
        }
        let digits = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        // Not the inside of another token (`1,024.5`, `v0.3`, `x1.5`).
        let preceded = start > 0 && (b[start - 1].is_ascii_alphanumeric() || b"._,".contains(&b[start - 1]));
        if i > digits && i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit() && !preceded {
            i += 1;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            // A dotted version (`1.2.3`) is not a figure.
            let dotted = i + 1 < b.len() && b[i] == b'.' && b[i + 1].is_ascii_digit();
            if !dotted {
                out.push(text[start..i].to_string());
            }
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
        } else {
            i = start + 1;
        }
    }
    out
}

/// The existing markdown files that `text` (a file in `dir`) links to by relative path.
fn linked(text: &str, dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for part in text.split("](").skip(1) {
        let target = part.split([')', '#', ' ']).next().unwrap_or("");
        if target.ends_with(".md") && !target.contains("://") {
            let path = dir.join(target);
            if path.is_file() {
                out.push(path);
            }
        }
    }
    out
}

/// A document's `## ` sections: (title, text).
fn sections(readme: &str) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for line in readme.lines() {
        if let Some(title) = line.strip_prefix("## ") {
            out.push((title.to_string(), String::new()));
        } else if let Some((_, text)) = out.last_mut() {
            text.push_str(line);
            text.push('\n');
        }
    }
    out
}

/// The table rows of `text` outside fenced code blocks.
fn table_rows(text: &str) -> Vec<&str> {
    let mut in_block = false;
    let mut rows = Vec::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
        } else if !in_block && line.starts_with('|') {
            rows.push(line);
        }
    }
    rows
}

#[test]
fn every_number_in_a_readme_or_results_table_is_in_a_page_its_section_links() {
    let root = root();
    let mut checked = 0;
    let mut missing = Vec::new();
    for doc in ["README.md", "docs/RESULTS.md"] {
        let path = root.join(doc);
        let dir = path.parent().unwrap().to_path_buf();
        let text = fs::read_to_string(&path).unwrap();
        for (title, section) in sections(&text) {
            let numbers: BTreeSet<String> = table_rows(&section).iter().flat_map(|r| decimals(r)).collect();
            if numbers.is_empty() {
                continue;
            }
            let mut pages = linked(&section, &dir);
            for page in pages.clone() {
                let page_text = fs::read_to_string(&page).unwrap();
                pages.extend(linked(&page_text, page.parent().unwrap()));
            }
            let sources: BTreeSet<String> =
                pages.iter().flat_map(|p| decimals(&fs::read_to_string(p).unwrap())).collect();
            for n in &numbers {
                if !sources.contains(n) {
                    missing.push(format!("{doc}, \"{title}\": {n}"));
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 200, "only {checked} numbers found in the tables: the parsing is broken");
    assert!(missing.is_empty(), "figures in no page the section links to:\n{}", missing.join("\n"));
}

#[test]
fn decimals_are_read_as_written() {
    assert_eq!(
        decimals("| -23.16 ± 0.42 | 0.56 / 0.21 | 10,000 | v0.3.0 | 1.2.3 |"),
        ["-23.16", "0.42", "0.56", "0.21"]
    );
}
