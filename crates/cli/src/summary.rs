//! The lines `chrono train` and `chrono eval` end with, as templates: `{}` stands for a field,
//! everything else is printed as written. The README quotes one of each; the test below checks
//! that a quoted line has the template's every word, so a changed line cannot leave the
//! README behind.

/// `chrono train`'s last line: units done and their name, env steps, updates, seconds, env
/// steps/s, updates/s, the evaluation's mean and 95% interval, the references beside it, the
/// run directory.
pub(crate) const TRAIN: &str =
    "{} {}, {} env steps, {} updates in {} s: {} env steps/s, {} updates/s; eval return {} +- {} {}; run in {}";

/// `chrono eval`'s last line: what was fine-tuned, the task, units done and their name, env
/// steps, updates, seconds, the evaluation's mean and 95% interval, the start and references
/// beside it, the curve's file.
pub(crate) const EVAL: &str =
    "fine-tuned {} on task {} for {} {} ({} env steps, {} updates) in {} s: eval return {} +- {} {}; {}";

/// `template` with its `{}` replaced by `fields` in order.
pub(crate) fn fill(template: &str, fields: &[String]) -> String {
    let mut out = String::new();
    let mut fields = fields.iter();
    let mut pieces = template.split("{}").peekable();
    while let Some(piece) = pieces.next() {
        out.push_str(piece);
        if pieces.peek().is_some() {
            out.push_str(fields.next().map_or("", String::as_str));
        }
    }
    out
}

/// Whether `line` is `template` with a non-empty text in place of each `{}` (each field ends at
/// the first occurrence of the text after it; the last runs to the template's end).
#[cfg(test)]
pub(crate) fn matches(template: &str, line: &str) -> bool {
    let pieces: Vec<&str> = template.split("{}").collect();
    let Some(mut rest) = line.strip_prefix(pieces[0]) else { return false };
    for (k, piece) in pieces.iter().enumerate().skip(1) {
        if k + 1 == pieces.len() {
            return rest.strip_suffix(piece).is_some_and(|field| !field.is_empty());
        }
        // At least one character of field, then the next piece.
        let Some((first, _)) = rest.char_indices().nth(1) else { return false };
        match rest[first..].find(piece) {
            Some(i) => rest = &rest[first + i + piece.len()..],
            None => return false,
        }
    }
    rest.is_empty()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_filled_template_matches_it_and_another_line_does_not() {
        let fields: Vec<String> = (1..=11).map(|i| format!("f{i}")).collect();
        let line = fill(TRAIN, &fields);
        assert_eq!(
            line,
            "f1 f2, f3 env steps, f4 updates in f5 s: f6 env steps/s, f7 updates/s; eval return f8 +- f9 f10; run in f11"
        );
        assert!(matches(TRAIN, &line));
        assert!(!matches(TRAIN, &line.replace("updates/s", "updates per s")));
        assert!(!matches(TRAIN, &line.replace("f1 ", "")), "a field left empty");
        assert!(matches(EVAL, &fill(EVAL, &fields[..11])));
        assert!(!matches(EVAL, &line));
    }

    /// The README's quoted end-of-run lines (under "What the main job prints") have the
    /// binary's format.
    #[test]
    fn the_readme_quotes_the_lines_the_binary_prints() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
        let (mut train, mut eval) = (0, 0);
        let mut in_block = false;
        for line in readme.lines() {
            if line.trim_start().starts_with("```") {
                in_block = !in_block;
                continue;
            }
            if !in_block {
                continue;
            }
            if line.starts_with("fine-tuned ") {
                assert!(
                    matches(EVAL, line),
                    "README.md quotes an eval line the binary does not print:\n{line}\n{EVAL}"
                );
                eval += 1;
            } else if line.starts_with(|c: char| c.is_ascii_digit()) && line.contains(" env steps, ") {
                assert!(
                    matches(TRAIN, line),
                    "README.md quotes a train line the binary does not print:\n{line}\n{TRAIN}"
                );
                train += 1;
            }
        }
        assert!(train >= 1 && eval >= 1, "README.md's quoted train / eval lines not found ({train} / {eval})");
    }
}
