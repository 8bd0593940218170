//! The real `chrono` binary: `render` (SVG and GIF, the same episode as `rollout`, bad input).
use std::path::PathBuf;
use std::process::{Command, Output};

fn chrono(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chrono")).args(args).output().expect("run chrono")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("chrono-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The number after `marker` in `text`, e.g. the team return a command prints.
fn number_after(text: &str, marker: &str) -> String {
    let at = text.find(marker).unwrap_or_else(|| panic!("no '{marker}' in {text}")) + marker.len();
    text[at..].split(|c: char| c == ';' || c.is_whitespace()).next().unwrap().to_string()
}

#[test]
fn renders_svg_and_gif_of_the_rollout_episode() {
    let (svg, gif, csv) = (tmp("ep.svg"), tmp("ep.GIF"), tmp("ep.csv"));
    let common = ["--task", "3", "--seed", "11", "--policy", "scripted"];
    let run = |out: &PathBuf| {
        let mut args = vec!["render", "--out", out.to_str().unwrap()];
        args.extend_from_slice(&common);
        ok(&chrono(&args))
    };
    let said = run(&svg);
    let doc = std::fs::read_to_string(&svg).unwrap();
    assert!(doc.starts_with("<?xml") && doc.trim_end().ends_with("</svg>"));
    assert_eq!(doc.matches(r#"class="frame""#).count(), 26, "reset + 25 steps");
    assert!(doc.contains("task 3 (order 1\u{2192}2\u{2192}0) · scripted · seed 11"), "title");
    run(&svg);
    assert_eq!(doc, std::fs::read_to_string(&svg).unwrap(), "same arguments, same bytes");

    run(&gif);
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF89a"), "a GIF, whatever the case of its extension");
    assert_eq!(bytes.last(), Some(&0x3b), "ends with the GIF trailer");

    // The same episode `chrono rollout` plays with the same arguments: same team return.
    let mut args = vec!["rollout", "--out", csv.to_str().unwrap()];
    args.extend_from_slice(&common);
    let rolled = ok(&chrono(&args));
    assert_eq!(number_after(&said, "team return "), number_after(&rolled, "mean team return "), "{said}\n{rolled}");
}

#[test]
fn bad_arguments_give_one_line_and_no_file() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("ep.png");
    let svg = dir.join("ep.svg");
    let (p, s) = (png.to_str().unwrap(), svg.to_str().unwrap());
    for (args, code, needle) in [
        (vec!["render", "--task", "0", "--out", p], 2, "--out"),
        (vec!["render", "--task", "0", "--out", "noext"], 2, "must end in .svg or .gif"),
        (vec!["render", "--task", "6", "--out", s], 2, "--task 6: must be between 0 and 5"),
        (vec!["render", "--task", "0", "--policy", "nope", "--out", s], 2, "--policy nope"),
        (vec!["render", "--task", "0", "--size", "10", "--out", s], 2, "--size 10: must be between 160 and 2000"),
        (
            vec!["render", "--task", "0", "--out", "/nonexistent-dir/ep.svg"],
            2,
            "--out /nonexistent-dir/ep.svg: its folder /nonexistent-dir does not exist",
        ),
        (vec!["render", "--task", "0", "--out", "/nonexistent-dir/ep.gif"], 2, "--out /nonexistent-dir/ep.gif"),
    ] {
        let r = chrono(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!png.exists() && !svg.exists(), "{args:?} left a file behind");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "no temp file left either");
}
