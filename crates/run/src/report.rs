//! The report of an experiment directory: its tables and figures, from its run CSVs (merging
//! what the shards of a distributed experiment wrote into the same folder).
use std::path::{Path, PathBuf};

use chrono_report::{
    aggregate, read_curves, read_references, render_tables, Curve, MethodRuns, PlotSpec, ReferenceRow, Series,
    TableSpec, TaskRuns, XAxis,
};

use crate::dir::{finetune_csv, CHECKPOINT, REFERENCES, TRAIN_CSV};
use crate::error::{write_owned, Context, Error, Result};
use crate::experiment::{ExperimentOut, EXPERIMENT_FILE};
use crate::signals;

/// Runs named in a "not finished" message before it says "and N more".
const MISSING_SHOWN: usize = 8;

/// The tables of an experiment (Markdown).
pub(crate) const TABLES: &str = "tables.md";

/// The curves `file` of the finished runs (their checkpoint exists) in `dir/<method>/[task<T>/]`,
/// in seed order; `root` is the experiment directory, for messages.
///
/// A finished run whose curve is missing, or is not a file, is an error naming the run and the
/// file: left out quietly, its rows would vanish from the tables. It is a fault (exit 1), not a
/// usage error (exit 2), by the rule of an unfinished plan: what is wrong is the experiment
/// directory, not an argument or a value the user gave, and no argument fixes it; restoring the
/// file or running the run again does. With `partial` the run is left out, and a warning says so.
fn seed_csvs(root: &Path, dir: &Path, file: &str, partial: bool) -> Result<Vec<PathBuf>> {
    let mut seeds: Vec<(u64, PathBuf)> = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(vec![]) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(s) = name.strip_prefix('s').and_then(|s| s.parse().ok()) else { continue };
        let run = e.path();
        if !run.join(CHECKPOINT).is_file() {
            continue;
        }
        let p = run.join(file);
        let odd = match std::fs::metadata(&p) {
            Ok(m) if m.is_file() => None,
            Ok(m) if m.is_dir() => Some("is a directory, not a file"),
            Ok(_) => Some("is not a regular file"),
            Err(_) => Some("is missing"),
        };
        let Some(odd) = odd else {
            seeds.push((s, p));
            continue;
        };
        let id = run.strip_prefix(root).unwrap_or(&run).display().to_string();
        let what = format!("{}: the finished run {id} ({CHECKPOINT} exists): its {file} {odd}", root.display());
        if !partial {
            return Err(crate::fault!(
                "{what}; restore it, or remove {} and run the experiment again (or chrono report --partial to leave the run out)",
                run.display()
            ));
        }
        eprintln!("warning: {what}; the run is left out (--partial)");
    }
    seeds.sort();
    Ok(seeds.into_iter().map(|(_, p)| p).collect())
}

/// A figure of the report, drawn as `<stem>.svg` and `<stem>.png`.
struct Figure {
    stem: String,
    series: Vec<Series>,
    spec: PlotSpec,
}

/// How a report ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reported {
    /// Every output written (their paths).
    Done(Vec<String>),
    /// Stopped by `signal` between two outputs: those written are whole, the others were not
    /// started (an earlier report's copy of one, if any, is untouched).
    Stopped {
        /// SIGINT or SIGTERM.
        signal: i32,
        /// The outputs written (their paths).
        written: Vec<String>,
        /// The outputs not written (their names in the experiment directory).
        not_written: Vec<String>,
    },
}

impl Reported {
    /// The one line that says what a stopped report wrote and what it did not.
    pub fn stopped_message(signal: i32, dir: &Path, written: &[String], not_written: &[String]) -> String {
        let wrote =
            if written.is_empty() { "nothing written".to_string() } else { format!("wrote {}", written.join(", ")) };
        let rest = if not_written.is_empty() {
            "nothing was left to write".to_string()
        } else {
            format!("not written: {}; run chrono report {} again for them", not_written.join(", "), dir.display())
        };
        format!("stopped by {}: {wrote}; {rest}", signals::name(signal))
    }
}

const METHODS: [(&str, &str); 3] = [("meta", "META"), ("dr", "DR"), ("random", "RANDOM")];

/// Colour of the scripted controller's line in the figures (grey, the palette's 8th).
const SCRIPTED_GREY: (u8, u8, u8) = chrono_report::plot::PALETTE[7];
/// Colour of the planner's line, the ceiling (black: above every method's colour).
const PLANNER_BLACK: (u8, u8, u8) = (0, 0, 0);

/// The scripted controller and the planner on the same evaluation episodes, as flat lines over
/// the x range of `first`: the honest reference and the ceiling a curve is read against (the
/// tables give all references).
fn reference_lines(references: &[ReferenceRow], first: Option<&Series>) -> Vec<Series> {
    let Some(first) = first else { return vec![] };
    let (x0, x1) = (first.x[0], first.x[first.x.len() - 1]);
    [("scripted", SCRIPTED_GREY), ("planner", PLANNER_BLACK)]
        .into_iter()
        .filter_map(|(policy, color)| {
            let r = references.iter().find(|r| r.policy == policy)?;
            Some(Series {
                label: r.display_name().to_string(),
                x: vec![x0, x1],
                mean: vec![r.mean, r.mean],
                ci95: None,
                color: Some(color),
            })
        })
        .collect()
}

/// Write `tables.md`, `fig5-pretraining.{svg,png}` and `fig6-task<T>.{svg,png}` into `dir`.
/// Unless `partial`, every run of the plan must be finished: otherwise an error lists the
/// missing ones (a shard that has not run, or has not finished), and nothing is written; so
/// does a finished run without its curve (see [`seed_csvs`]).
///
/// Everything is read and computed before the first file is written, so bad input fails with
/// nothing written; then the outputs are written one by one, each whole (chrono-files), and a
/// signal ([`signals::received`]) stops the report between two of them ([`Reported::Stopped`]):
/// a stop never cuts a figure short or leaves its temp file behind.
pub fn report(dir: &Path, partial: bool) -> Result<Reported> {
    let exp_path = dir.join(EXPERIMENT_FILE);
    let text = std::fs::read_to_string(&exp_path)
        .map_err(|_| Error::Usage(format!("{}: no {EXPERIMENT_FILE}: not an experiment directory", dir.display())))?;
    let exp: ExperimentOut = toml::from_str(&text).with_context(|| format!("{}", exp_path.display()))?;
    let cfg = exp.experiment;
    let plan = crate::plan::plan(&cfg, dir, exp.pretrained.as_deref().map(Path::new));
    let missing: Vec<&str> = plan.iter().filter(|r| !crate::plan::is_done(dir, r)).map(|r| r.id.as_str()).collect();
    if !missing.is_empty() {
        let mut list = missing.iter().take(MISSING_SHOWN).copied().collect::<Vec<_>>().join(", ");
        if missing.len() > MISSING_SHOWN {
            list.push_str(&format!(" and {} more", missing.len() - MISSING_SHOWN));
        }
        let what = format!("{}: {} of {} runs are not finished: {list}", dir.display(), missing.len(), plan.len());
        if !partial {
            return Err(crate::fault!("{what}; run the missing shards (or chrono report --partial for what is there)"));
        }
        eprintln!("warning: {what}; reporting the finished ones (--partial)");
    }
    let mut figures = Vec::new();

    // Figure 5: pre-training curves.
    let mut series = Vec::new();
    let mut references = Vec::new();
    for (m, label) in &METHODS[..2] {
        let paths = seed_csvs(dir, &dir.join("pretrain").join(m), TRAIN_CSV, partial)?;
        if paths.is_empty() {
            continue;
        }
        let r = paths[0].with_file_name(REFERENCES);
        if references.is_empty() && r.is_file() {
            references = read_references(&r)?;
        }
        let band = aggregate(&read_curves(&paths)?)?;
        series.push(Series::from_band(format!("{label} ({} seeds)", paths.len()), &band, XAxis::First));
    }
    let lines = reference_lines(&references, series.first());
    series.extend(lines);
    if !series.is_empty() {
        let spec = PlotSpec::pre_training(format!("{}: pre-training (training tasks)", cfg.name));
        figures.push(Figure { stem: "fig5-pretraining".into(), series, spec });
    }

    // Figure 6 and Tables 1-2: fine-tuning per test task.
    let mut tasks = Vec::new();
    for &t in &cfg.test_tasks {
        let mut methods = Vec::new();
        let mut references = Vec::new();
        for (m, label) in METHODS {
            let file = finetune_csv(t);
            let paths = seed_csvs(dir, &dir.join("finetune").join(m).join(format!("task{t}")), &file, partial)?;
            if paths.is_empty() {
                continue;
            }
            if references.is_empty() {
                let r = paths[0].with_file_name(REFERENCES);
                if r.is_file() {
                    references = read_references(&r)?;
                }
            }
            let seeds: Vec<Curve> = read_curves(&paths)?;
            methods.push(MethodRuns { method: label.to_string(), seeds });
        }
        if methods.is_empty() {
            continue;
        }
        let mut series = methods
            .iter()
            .map(|m| {
                Ok(Series::from_band(
                    format!("{} ({} seeds)", m.method, m.seeds.len()),
                    &aggregate(&m.seeds)?,
                    XAxis::EnvSteps,
                ))
            })
            .collect::<chrono_report::Result<Vec<Series>>>()?;
        let lines = reference_lines(&references, series.first());
        series.extend(lines);
        let spec = PlotSpec::fine_tuning(format!("{}: fine-tuning on task {t}", cfg.name));
        figures.push(Figure { stem: format!("fig6-task{t}"), series, spec });
        tasks.push(TaskRuns { task: t, methods, references });
    }
    if tasks.is_empty() {
        return Err(Error::Usage(format!("{}: no finished fine-tuning runs to report", dir.display())));
    }
    // The paper's Tables 1-2 are for beta = 1: show them only beside a beta = 1 protocol.
    let beta_1 = crate::config::load(&cfg.meta, &cfg.set, &[])?.cfg.env.beta == 1.0;
    let spec = TableSpec { steps: cfg.table_steps.clone(), with_paper: beta_1, ..Default::default() };
    let md = render_tables(&tasks, &spec)?;

    // The outputs, in the order they are written: each figure as SVG and PNG, then the tables.
    type Write<'a> = Box<dyn Fn(&Path) -> Result<()> + 'a>;
    let mut outputs: Vec<(String, Write<'_>)> = Vec::new();
    for f in &figures {
        for ext in ["svg", "png"] {
            outputs.push((
                format!("{}.{ext}", f.stem),
                Box::new(|p| Ok(chrono_report::plot_curves(&f.series, &f.spec, p)?)),
            ));
        }
    }
    outputs.push((TABLES.into(), Box::new(|p| write_owned(p, md.as_bytes(), "experiment directory"))));
    let mut written = Vec::new();
    for (k, (name, write)) in outputs.iter().enumerate() {
        if let Some(signal) = signals::received() {
            let not_written = outputs[k..].iter().map(|(n, _)| n.clone()).collect();
            return Ok(Reported::Stopped { signal, written, not_written });
        }
        let path = dir.join(name);
        // The figures' writer (plotters) replaces a link's target: a link is refused instead.
        crate::error::check_owned(&path, "experiment directory")?;
        write(&path)?;
        written.push(path.display().to_string());
    }
    match signals::received() {
        Some(signal) => Ok(Reported::Stopped { signal, written, not_written: vec![] }),
        None => Ok(Reported::Done(written)),
    }
}
