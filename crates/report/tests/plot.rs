//! Figures: both formats are written, non-empty, and carry their labels.

use chrono_report::curves::{aggregate, Curve, HEADER};
use chrono_report::plot::*;
use chrono_report::{Error, XAxis};
use std::path::Path;

/// Seeds of a synthetic fine-tuning curve: returns rise from `start` to `end` with seed noise.
fn seeds(start: f64, end: f64, n: usize) -> Vec<Curve> {
    (0..n)
        .map(|s| {
            let mut text = format!("{HEADER}\n");
            for ep in (0..=400u64).step_by(5) {
                let frac = ep as f64 / 400.0;
                let noise = ((ep as f64 * 0.37 + s as f64 * 1.7).sin()) * 2.0 + s as f64 - n as f64 / 2.0;
                let r = start + (end - start) * (1.0 - (-4.0 * frac).exp()) + noise;
                text.push_str(&format!("{ep},{},{},0.0,{r:?},1.0,2.0,10\n", 25 * ep, 10 * ep));
            }
            Curve::parse(text.as_bytes(), format!("s{s}.csv")).unwrap()
        })
        .collect()
}

fn figure6_series() -> Vec<Series> {
    [("META", -44.0, -37.0), ("DR", -45.0, -52.0), ("RANDOM", -121.0, -43.0)]
        .iter()
        .map(|&(m, a, b)| Series::from_band(m, &aggregate(&seeds(a, b, 5)).unwrap(), XAxis::EnvSteps))
        .collect()
}

/// plotters' SVG backend writes each text element's content on a line of its own.
fn svg_has_text(svg: &str, label: &str) -> bool {
    svg.lines().any(|l| l.trim() == label)
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 10_000, "{} is only {} bytes", path.display(), bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
}

#[test]
fn writes_svg_and_png_with_legend_labels() {
    let dir = tempfile::tempdir().unwrap();
    let spec = PlotSpec::fine_tuning("Figure 6: fine-tuning on task 4 (mean, 95% CI over 5 seeds)");
    let series = figure6_series();
    let svg = dir.path().join("fig6.svg");
    let png = dir.path().join("fig6.png");
    plot_curves(&series, &spec, &svg).unwrap();
    plot_curves(&series, &spec, &png).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.starts_with("<svg"), "{}", &text[..100.min(text.len())]);
    for label in [
        "META",
        "DR",
        "RANDOM",
        "fine-tuning env steps",
        "team return",
        "Figure 6: fine-tuning on task 4 (mean, 95% CI over 5 seeds)",
    ] {
        assert!(svg_has_text(&text, label), "SVG lacks the text `{label}`");
    }
    // The band: a filled polygon per method at 20% opacity.
    assert!(text.matches("<polygon").count() >= 3, "no shaded bands in the SVG");
    assert_png(&png);
    // For a human: CHRONO_REPORT_FIGURES=dir keeps copies to look at.
    if let Ok(keep) = std::env::var("CHRONO_REPORT_FIGURES") {
        std::fs::copy(&png, Path::new(&keep).join("fig6.png")).unwrap();
        std::fs::copy(&svg, Path::new(&keep).join("fig6.svg")).unwrap();
    }
}

#[test]
fn pre_training_epochs_single_seed_and_panels() {
    let dir = tempfile::tempdir().unwrap();
    // One seed: no band, still a figure.
    let one = aggregate(&seeds(-80.0, -40.0, 1)).unwrap();
    assert!(one.ci95.is_none());
    let s = vec![Series::from_band("META (1 seed)", &one, XAxis::First)];
    let out = dir.path().join("fig5.svg");
    plot_curves(&s, &PlotSpec::pre_training("Figure 5"), &out).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(svg_has_text(&text, "pre-training epochs") && svg_has_text(&text, "META (1 seed)"));
    assert_eq!(text.matches("<polygon").count(), 0, "a single seed has no band");
    // Figure 9 style grid.
    let panels: Vec<Panel> = [1.0, 1.5, 2.0, 3.0]
        .iter()
        .map(|b| Panel {
            title: format!("β = {b}, fine-tuning"),
            x_label: "fine-tuning env steps".into(),
            series: figure6_series()[..2].to_vec(),
        })
        .collect();
    let png = dir.path().join("fig9.png");
    plot_panels(&panels, 2, &PlotSpec::fine_tuning("Figure 9: β sweep"), &png).unwrap();
    assert_png(&png);
    let svg = dir.path().join("fig9.svg");
    plot_panels(&panels, 2, &PlotSpec::fine_tuning("Figure 9: β sweep"), &svg).unwrap();
    assert!(svg_has_text(&std::fs::read_to_string(&svg).unwrap(), "β = 3, fine-tuning"));
    if let Ok(keep) = std::env::var("CHRONO_REPORT_FIGURES") {
        std::fs::copy(&png, Path::new(&keep).join("fig9.png")).unwrap();
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let spec = PlotSpec::fine_tuning("x");
    let s = figure6_series();
    assert!(matches!(plot_curves(&s, &spec, dir.path().join("fig.pdf")), Err(Error::Plot { .. })));
    assert!(matches!(plot_curves(&[], &spec, dir.path().join("fig.svg")), Err(Error::Plot { .. })));
    let mut bad = s[0].clone();
    bad.mean[3] = f64::NAN;
    let err = plot_curves(&[bad], &spec, dir.path().join("fig.svg")).unwrap_err();
    assert!(err.to_string().contains("non-finite"), "{err}");
    let mut short = s[0].clone();
    short.mean.pop();
    assert!(matches!(plot_curves(&[short], &spec, dir.path().join("fig.svg")), Err(Error::Plot { .. })));
    // A directory that does not exist: refused before drawing, naming the folder.
    let err = plot_curves(&s, &spec, dir.path().join("no/such/dir/fig.png")).unwrap_err();
    assert!(matches!(err, Error::Write(_)) && err.to_string().contains("does not exist"), "{err:?}");
}
