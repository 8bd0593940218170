//! What `chrono train` and `chrono eval` share around a training call: the reporter that writes
//! CSV rows, drives the progress bar, saves states every `checkpoint-every` units and turns a
//! signal into `Flow::Stop`; and [`drive`], which runs the protocol from a state and handles
//! how it ends (finished, stopped by a signal, a numeric fault).
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, Result};
use chrono_env::Flow;
use chrono_meta::{EvalRow, Reporter, TrainState};

use crate::rundir::CsvLog;
use crate::signals;
use crate::state::{self, Header};

/// The fields of one evaluation row (floats in their shortest exact form).
pub fn row_fields(r: &EvalRow) -> Vec<String> {
    vec![
        r.episodes.to_string(),
        r.env_steps.to_string(),
        r.updates.to_string(),
        format!("{:.3}", r.wall_s),
        format!("{:?}", r.eval.mean),
        format!("{:?}", r.eval.ci95),
        format!("{:?}", r.eval.std),
        r.eval.n.to_string(),
    ]
}

/// Writes rows to a CSV, drives the progress bar and saves training states.
pub struct RunReporter {
    /// The CSV.
    pub csv: CsvLog,
    /// The bar.
    pub bar: indicatif::ProgressBar,
    /// Time of the start, for steps/s.
    pub start: Instant,
    /// Last evaluation mean.
    pub last: f64,
    /// The run directory (states go to its `state/`).
    pub dir: PathBuf,
    /// Command and kind written into every state.
    pub header: Header,
    /// Units between states (0: only the first and when stopped).
    pub every: u64,
    /// Units of the whole run.
    pub total: u64,
    /// Test hook (`--stop-after`): stop as if interrupted by SIGINT after this many units.
    pub stop_after: Option<u64>,
    /// The newest state written (or resumed from): units done and folder.
    pub saved: Option<(u64, PathBuf)>,
    /// Units completed so far.
    pub done: u64,
    /// The signal that stopped the run.
    pub stopped: Option<i32>,
    /// A row that was not finite (a numeric fault found at evaluation).
    pub bad_row: bool,
}

impl RunReporter {
    /// Save `state` now (the CSV is fsynced first, so every row the state counts is on disk).
    pub fn save(&mut self, state: &TrainState) -> Result<PathBuf> {
        self.csv.sync()?;
        self.header.csv_rows = self.csv.rows();
        let dir = state::save(&self.dir, state, &self.header)?;
        self.saved = Some((state.done, dir.clone()));
        Ok(dir)
    }
}

impl Reporter for RunReporter {
    fn row(&mut self, r: &EvalRow) -> chrono_meta::Result<Flow> {
        if !r.eval.mean.is_finite() {
            self.bad_row = true;
            return Err(chrono_meta::Error::NonFinite {
                what: format!("evaluation return ({})", r.eval.mean),
                place: format!("the evaluation after unit {}", r.episodes),
            });
        }
        self.csv.row(&row_fields(r)).map_err(|e| chrono_meta::Error::Report(format!("{e:#}")))?;
        self.last = r.eval.mean;
        Ok(Flow::Continue)
    }

    fn progress(&mut self, done: u64, env_steps: u64) -> Flow {
        self.done = done;
        self.bar.set_position(done);
        if done % 10 == 0 {
            let sps = env_steps as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
            self.bar.set_message(format!("{sps:.0} env steps/s | eval {:.2}", self.last));
        }
        if self.stopped.is_none() {
            self.stopped = signals::received().or(self.stop_after.filter(|&k| done >= k).map(|_| signals::SIGINT));
        }
        if self.stopped.is_some() {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }

    fn checkpoint(&mut self, state: &TrainState) -> chrono_meta::Result<()> {
        // None after the last unit: the run's checkpoint is written next, and a finished run
        // keeps no states.
        let due = self.every > 0 && state.done % self.every == 0;
        if (due || self.stopped.is_some()) && state.done < self.total {
            self.save(state).map_err(|e| chrono_meta::Error::Report(format!("saving the training state: {e:#}")))?;
        }
        Ok(())
    }
}

/// A reporter that writes nothing and stops after `stop_at` units (to rebuild a state).
struct Silent {
    stop_at: u64,
}

impl Reporter for Silent {
    fn row(&mut self, _: &EvalRow) -> chrono_meta::Result<Flow> {
        Ok(Flow::Continue)
    }
    fn progress(&mut self, done: u64, _: u64) -> Flow {
        if done >= self.stop_at {
            Flow::Stop
        } else {
            Flow::Continue
        }
    }
}

/// How a training call ended.
pub enum Ending {
    /// Every unit done; the last row.
    Finished(EvalRow),
    /// Stopped by this signal; its state is saved.
    Stopped(i32),
}

/// Run the protocol `run` from `state` with `rep` and sort out how it ended. `load` reads a
/// saved state folder back (to rebuild the state of the last finite unit after a numeric
/// fault). A fresh state (no state saved yet) is saved first, so every run can be resumed.
pub fn drive(
    rep: &mut RunReporter,
    state: &mut TrainState,
    load: &dyn Fn(&Path) -> Result<TrainState>,
    run: &dyn Fn(&mut TrainState, &mut dyn Reporter) -> chrono_meta::Result<EvalRow>,
) -> Result<Ending> {
    if rep.saved.is_none() {
        rep.save(state)?;
    }
    rep.done = state.done;
    let result = run(state, rep);
    rep.bar.finish_and_clear();
    rep.csv.sync()?;
    match result {
        Ok(last) => match rep.stopped {
            Some(sig) if state.done < rep.total => Ok(Ending::Stopped(sig)),
            _ => Ok(Ending::Finished(last)),
        },
        Err(e @ chrono_meta::Error::NonFinite { .. }) => {
            // The state in memory is mid-unit. Rebuild the last finite one (the unit before the
            // fault, or before the row that was not finite) from the newest saved state: training
            // is deterministic, so replaying the units in between gives it bit for bit.
            let target = if rep.bad_row { rep.done.saturating_sub(1) } else { rep.done };
            let note = match fault_state(rep, target, load, run) {
                Ok(dir) => format!("the state of the last finite unit ({target}) is {}", dir.display()),
                Err(err) => format!("no state of the last finite unit could be written ({err:#})"),
            };
            Err(anyhow!("{e}; {note}"))
        }
        Err(e) => Err(e.into()),
    }
}

fn fault_state(
    rep: &mut RunReporter,
    target: u64,
    load: &dyn Fn(&Path) -> Result<TrainState>,
    run: &dyn Fn(&mut TrainState, &mut dyn Reporter) -> chrono_meta::Result<EvalRow>,
) -> Result<PathBuf> {
    let (unit, dir) = rep.saved.clone().ok_or_else(|| anyhow!("no state was saved"))?;
    if unit == target {
        return Ok(dir);
    }
    let mut st = load(&dir)?;
    run(&mut st, &mut Silent { stop_at: target })?;
    if st.done != target {
        return Err(anyhow!("replaying from {} reached unit {}, not {target}", dir.display(), st.done));
    }
    rep.save(&st)
}

/// Print how to continue a stopped run and exit with the signal's code (130, 143).
pub fn exit_stopped(sig: i32, command: &str, dir: &Path, done: u64, unit: &str, saved: Option<&Path>) -> ! {
    let at = saved.map(|p| p.display().to_string()).unwrap_or_else(|| "(none)".into());
    eprintln!(
        "stopped by {} after {done} {unit}: state saved in {at}; continue with `chrono {command} --resume {}`",
        signals::name(sig),
        dir.display()
    );
    std::process::exit(signals::exit_code(sig))
}

/// What a finished run's last line sets its result against: the run's own first evaluation
/// (for fine-tuning, the zero-shot return) and the scripted controller on the same evaluation
/// episodes (`references.csv`), so a number is never printed without its yardstick.
pub fn yardsticks(dir: &Path, csv: &Path, with_start: bool) -> String {
    let first_mean = || -> Option<f64> {
        let mut r = csv::Reader::from_path(csv).ok()?;
        let col = r.headers().ok()?.iter().position(|h| h == "mean_return")?;
        r.records().next()?.ok()?.get(col)?.parse().ok()
    };
    let reference = |name: &str| -> Option<f64> {
        let mut r = csv::Reader::from_path(dir.join(crate::rundir::REFERENCES)).ok()?;
        r.records().flatten().find(|rec| rec.get(0) == Some(name))?.get(1)?.parse().ok()
    };
    let mut parts = Vec::new();
    if with_start {
        if let Some(s) = first_mean() {
            parts.push(format!("start {s:.2}"));
        }
    }
    match reference("scripted") {
        Some(s) => parts.push(format!("scripted controller {s:.2} on the same episodes")),
        None => parts.push("no references.csv".into()),
    }
    format!("({})", parts.join("; "))
}
