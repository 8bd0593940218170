//! "Did you mean": the nearest key or value to a misspelt one, and errors explained in the
//! config's own words.
/// `section.name`, unless `name` is already dotted under `section` (or there is no section).
pub(super) fn dotted(section: &str, name: &str) -> String {
    if section.is_empty() || name.starts_with(&format!("{section}.")) {
        name.to_string()
    } else {
        format!("{section}.{name}")
    }
}

/// A "did you mean" for a value from a list (`must be one of none, inferred, oracle`).
pub(super) fn explain_value(why: &str) -> String {
    explain(why)
}

/// The candidate nearest `bad`, if near enough to be a typo.
pub(super) fn nearest<'a>(bad: &str, candidates: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .map(|cand| (edit_distance(bad, cand), cand))
        .min()
        .filter(|(d, cand)| *d > 0 && *d <= (cand.len() / 3).max(2))
        .map(|(_, c)| c)
}

/// One line, with a "did you mean" for a misspelled key or value, and a section named as a
/// table rather than by its Rust type.
pub(crate) fn explain(message: &str) -> String {
    let msg = message.trim().replace('\n', " ");
    // serde: "invalid type: integer `3`, expected struct EnvSection"
    if let Some((head, ty)) = msg.split_once(", expected struct ") {
        if ty.ends_with("Section")
            || ty.ends_with("Config")
            || ty == "Schedule"
            || ty == "MappoBudget"
            || ty == "MappoPretrain"
        {
            return format!("{head}, expected a table of keys");
        }
    }
    // serde: "unknown field `betta`, expected one of `agents`, `beta`, ..." and the same for
    // an enum's "unknown variant `PD`, expected one of `none`, `pd`, ...".
    for prefix in ["unknown field `", "unknown variant `"] {
        if let Some(rest) = msg.strip_prefix(prefix) {
            let Some((bad, expected)) = rest.split_once('`') else { return msg };
            return match nearest(bad, expected.split('`').skip(1).step_by(2)) {
                Some(cand) => format!("{msg} (did you mean `{cand}`?)"),
                None => msg,
            };
        }
    }
    // chrono's own: `"orcale": must be one of none, inferred, oracle`.
    if let Some((value, list)) = msg.split_once(": must be one of ") {
        let bad = value.rsplit(' ').next().unwrap_or(value).trim_matches('"');
        if let Some(cand) = nearest(bad, list.split(", ")) {
            return format!("{msg} (did you mean \"{cand}\"?)");
        }
    }
    msg
}

/// Levenshtein distance (keys are short).
pub(super) fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != cb)).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
