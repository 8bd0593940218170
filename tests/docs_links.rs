//! Every relative link a reader can follow in the documents points at something that exists: a
//! moved or folded page fails here, not in a newcomer's browser.
//!
//! The documents: README.md, crates/python/README.md and every `.md` under docs/. A link is
//! `[text](target)`, `![alt](target)` or a reference definition `[label]: target`, outside fenced
//! code blocks and inline code spans; links to `http://`, `https://` and `mailto:` are not
//! checked. The target's path (before `#` and `?`, percent-decoded, relative to the document's
//! directory, or to the repository root when it starts with `/`) must exist, as a file or a
//! directory; when it is a markdown file and the link has an anchor, one of the target's headings
//! must have that anchor as its GitHub slug (lowercase, spaces to `-`, punctuation other than `-`
//! and `_` dropped, `-1`, `-2`, ... after repeats).
use std::collections::HashMap;
use std::fs;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// README.md, crates/python/README.md and every markdown file under docs/, sorted.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut docs = vec![root.join("README.md"), root.join("crates/python/README.md")];
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        let entries = fs::read_dir(&dir).unwrap_or_else(|e| panic!("read {}: {e}", dir.display()));
        for entry in entries {
            let path = entry.unwrap_or_else(|e| panic!("read {}: {e}", dir.display())).path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|x| x == "md") {
                docs.push(path);
            }
        }
    }
    docs.sort();
    docs
}

/// The lines of a markdown text outside fenced code blocks (``` or ~~~, three or more), with
/// their 0-based line numbers.
fn outside_fences(text: &str) -> Vec<(usize, &str)> {
    let mut lines = Vec::new();
    let mut fence: Option<(u8, usize)> = None;
    for (n, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let c = t.bytes().next().unwrap_or(b' ');
        let run = t.bytes().take_while(|b| *b == c).count();
        let is_marker = (c == b'`' || c == b'~') && run >= 3;
        match fence {
            Some((open, open_run)) => {
                if is_marker && c == open && run >= open_run && t[run..].trim().is_empty() {
                    fence = None;
                }
            }
            None if is_marker => fence = Some((c, run)),
            None => lines.push((n, line)),
        }
    }
    lines
}

/// The line with its inline code spans (a run of backticks up to the next run of the same length)
/// blanked out; a run without a closing one stays as it is.
fn blank_code_spans(line: &str) -> String {
    let chars: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < chars.len() {
        if chars[i] != '`' {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let run = chars[i..].iter().take_while(|c| **c == '`').count();
        let mut j = i + run;
        let mut close = None;
        while j < chars.len() {
            if chars[j] == '`' {
                let r = chars[j..].iter().take_while(|c| **c == '`').count();
                if r == run {
                    close = Some(j);
                    break;
                }
                j += r;
            } else {
                j += 1;
            }
        }
        match close {
            Some(j) => {
                out.push_str(&" ".repeat(j + run - i));
                i = j + run;
            }
            None => {
                out.push_str(&"`".repeat(run));
                i += run;
            }
        }
    }
    out
}

/// The link targets of one line (code spans already blanked): inline links and images, then a
/// reference definition if the line is one. A target in `<...>` is what the brackets hold; else it
/// ends at whitespace (a title follows) or at the `)` that closes the link.
fn link_targets(line: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let target = if let Some(inner) = after.strip_prefix('<') {
            inner.split('>').next().unwrap_or("")
        } else {
            let mut depth = 0usize;
            let mut end = after.len();
            for (k, c) in after.char_indices() {
                match c {
                    '(' => depth += 1,
                    ')' if depth == 0 => {
                        end = k;
                        break;
                    }
                    ')' => depth -= 1,
                    c if c.is_whitespace() => {
                        end = k;
                        break;
                    }
                    _ => {}
                }
            }
            &after[..end]
        };
        targets.push(target.to_string());
        rest = after;
    }
    let t = line.trim_start();
    if line.len() - t.len() <= 3 && t.starts_with('[') && !t.starts_with("[^") {
        if let Some(close) = t.find(']') {
            if let Some(def) = t[close..].strip_prefix("]:") {
                if let Some(target) = def.split_whitespace().next() {
                    targets.push(target.trim_start_matches('<').trim_end_matches('>').to_string());
                }
            }
        }
    }
    targets
}

fn is_external(target: &str) -> bool {
    let t = target.to_ascii_lowercase();
    ["http://", "https://", "mailto:"].iter().any(|p| t.starts_with(p))
}

/// `%XX` sequences decoded (as UTF-8, lossily); anything else kept.
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(b);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The text of an ATX heading line (`#` to `######`, then a space or the end), without its
/// optional closing `#`s.
fn atx_heading(line: &str) -> Option<&str> {
    let t = line.trim_start();
    if line.len() - t.len() > 3 {
        return None;
    }
    let hashes = t.bytes().take_while(|b| *b == b'#').count();
    if !(1..=6).contains(&hashes) {
        return None;
    }
    let rest = &t[hashes..];
    if !rest.is_empty() && !rest.starts_with(' ') && !rest.starts_with('\t') {
        return None;
    }
    let rest = rest.trim();
    let stripped = rest.trim_end_matches('#');
    Some(if stripped.is_empty() || stripped.ends_with(' ') || stripped.ends_with('\t') {
        stripped.trim_end()
    } else {
        rest
    })
}

/// The text with the `(target)` of every `[text](target)` removed, so a heading's slug is made of
/// what it shows.
fn strip_link_targets(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(at) = rest.find("](") {
        out.push_str(&rest[..at]);
        let after = &rest[at + 2..];
        rest = match after.find(')') {
            Some(end) => &after[end + 1..],
            None => "",
        };
    }
    out.push_str(rest);
    out
}

/// GitHub's anchor for a heading: lowercase, each space a `-`, letters, digits, `-` and `_` kept,
/// every other character dropped.
fn slug(heading: &str) -> String {
    strip_link_targets(heading)
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a markdown text's headings, in order, repeats numbered as GitHub does.
fn heading_slugs(text: &str) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    let mut slugs = Vec::new();
    for (_, line) in outside_fences(text) {
        let Some(heading) = atx_heading(line) else { continue };
        let base = slug(heading);
        let count = seen.entry(base.clone()).or_insert(0);
        slugs.push(if *count == 0 { base } else { format!("{base}-{count}") });
        *count += 1;
    }
    slugs
}

#[test]
fn every_relative_link_in_the_docs_points_at_something_that_exists() {
    let root = root();
    let mut broken = Vec::new();
    let mut checked = 0;
    let mut anchors: HashMap<PathBuf, Vec<String>> = HashMap::new();
    for doc in documents(&root) {
        let text = fs::read_to_string(&doc).unwrap_or_else(|e| panic!("read {}: {e}", doc.display()));
        let name = doc.strip_prefix(&root).unwrap_or(&doc).display().to_string();
        let dir = doc.parent().expect("a document has a directory").to_path_buf();
        for (n, line) in outside_fences(&text) {
            for target in link_targets(&blank_code_spans(line)) {
                if target.is_empty() || is_external(&target) {
                    continue;
                }
                checked += 1;
                let (path, anchor) = target.split_once('#').unwrap_or((target.as_str(), ""));
                let path = percent_decode(path.split('?').next().unwrap_or(""));
                let dest = if path.is_empty() {
                    doc.clone()
                } else if let Some(from_root) = path.strip_prefix('/') {
                    root.join(from_root)
                } else {
                    dir.join(&path)
                };
                if !dest.exists() {
                    broken.push(format!("{name}:{}: ({target}): {path} does not exist", n + 1));
                    continue;
                }
                if anchor.is_empty() || !dest.is_file() || dest.extension().is_none_or(|x| x != "md") {
                    continue;
                }
                let slugs = anchors.entry(dest.clone()).or_insert_with(|| {
                    heading_slugs(&fs::read_to_string(&dest).unwrap_or_else(|e| panic!("read {}: {e}", dest.display())))
                });
                let wanted = percent_decode(anchor).to_lowercase();
                if !slugs.contains(&wanted) {
                    broken.push(format!("{name}:{}: ({target}): no heading with the anchor #{wanted}", n + 1));
                }
            }
        }
    }
    assert!(checked >= 20, "only {checked} relative links found: the extraction is broken");
    assert!(broken.is_empty(), "{} broken relative link(s):\n{}", broken.len(), broken.join("\n"));
}

#[test]
fn links_are_found_outside_code_and_anchors_follow_github() {
    let md = "See [a](docs/a.md#x-y) and ![b](fig.png \"t\") and `[c](no.md)`.\n```sh\n[d](no.md)\n```\n[e]: ref.md\n<https://x.y> [f](https://x.y) [g](<sp ace.md>)\n";
    let found: Vec<String> = outside_fences(md).iter().flat_map(|(_, l)| link_targets(&blank_code_spans(l))).collect();
    assert_eq!(found, ["docs/a.md#x-y", "fig.png", "ref.md", "https://x.y", "sp ace.md"]);
    assert!(is_external("https://x.y") && is_external("MAILTO:a@b") && !is_external("docs/a.md"));
    assert_eq!(percent_decode("a%20b.md"), "a b.md");
    assert_eq!(
        slug("Does META beat DR and RANDOM where the order matters?"),
        "does-meta-beat-dr-and-random-where-the-order-matters"
    );
    assert_eq!(slug("The paper's protocol beside the paper"), "the-papers-protocol-beside-the-paper");
    assert_eq!(slug("`chrono eval`'s default, beta 1.5 → [N = 4](x.md)"), "chrono-evals-default-beta-15--n--4");
    assert_eq!(atx_heading("## Results ##"), Some("Results"));
    assert_eq!(atx_heading("#hashtag"), None);
    assert_eq!(heading_slugs("# A\n## A\n```\n# A\n```\n### A!\n"), ["a", "a-1", "a-2"]);
}
