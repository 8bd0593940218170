//! The one driver of a training run, for `chrono train` (single task, META, DR) and `chrono
//! eval` (fine-tuning) alike: it runs the protocol from a state with a reporter that writes the
//! CSV rows, drives the progress bar, saves states every `checkpoint-every` units and turns a
//! signal into `Flow::Stop`; it sorts out how the run ended (finished: the checkpoint is
//! written and the states removed; stopped by a signal: the state is saved; a numeric fault:
//! the state of the last finite unit is rebuilt and named).
//!
//! The driver is the same for both learners; what a unit is, is the learner's and the
//! protocol's ([`Unit`]): for MADDPG an episode (single-task training, fine-tuning) or an
//! epoch (pre-training), for MAPPO one PPO iteration (a rollout of `mappo.envs` worlds for
//! `mappo.rollout-steps` steps, then its minibatch epochs). A protocol reports to the driver
//! through chrono-meta's [`Units`] and continues a state that is [`state::Saved`].
use std::path::{Path, PathBuf};
use std::time::Instant;

use chrono_env::Flow;
use chrono_meta::EvalRow;
pub use chrono_meta::{report_unit, Units};

use crate::csv_log::CsvLog;
use crate::dir::{CHECKPOINT, REFERENCES};
use crate::error::Result;
use crate::fault;
use crate::signals;
use crate::state::{self, Header, Saved};

/// What a run counts: episodes (MADDPG single-task training, fine-tuning), epochs
/// (pre-training) or PPO iterations (MAPPO training and fine-tuning).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Episodes; the CSV's first column is `episode`.
    Episodes,
    /// Epochs of pre-training; the CSV's first column is `epoch`.
    Epochs,
    /// PPO iterations; the CSV's first column is `iteration`.
    Iterations,
}

impl Unit {
    /// Plural, for messages and the progress bar.
    pub fn name(&self) -> &'static str {
        match self {
            Unit::Episodes => "episodes",
            Unit::Epochs => "epochs",
            Unit::Iterations => "iterations",
        }
    }

    /// The CSV's first column.
    pub fn column(&self) -> &'static str {
        match self {
            Unit::Episodes => "episode",
            Unit::Epochs => "epoch",
            Unit::Iterations => "iteration",
        }
    }

    /// The learning curve's header.
    pub fn header(&self) -> String {
        chrono_report::curves::header(self.column())
    }
}

/// The CSV row of one evaluation, in the schema `chrono report` reads ([`chrono_report::curves::Row`]).
pub(crate) fn curve_row(r: &EvalRow) -> chrono_report::curves::Row {
    chrono_report::curves::Row {
        x: r.episodes,
        env_steps: r.env_steps,
        updates: r.updates,
        wall_s: r.wall_s,
        mean_return: r.eval.mean,
        ci95: r.eval.ci95,
        std: r.eval.std,
        n: r.eval.n as u64,
    }
}

/// The protocol a run drives: continue `state` to the end, reporting to the reporter.
pub(crate) type Protocol<'a, S> = dyn Fn(&mut S, &mut dyn Units<S>) -> Result<EvalRow> + 'a;

/// One run to drive: what it is, how long, how often it saves, and its protocol.
pub(crate) struct Job<'a, S: Saved> {
    /// The run directory (held by the caller's lock).
    pub dir: &'a Path,
    /// The config the run started from ([`crate::dir::RunDir::pin`]), pinned in every state.
    pub pin: &'a [u8],
    /// Command and kind written into every state (its `csv_rows` is filled in when saving).
    pub header: Header,
    /// What the run counts.
    pub unit: Unit,
    /// Units of the whole run.
    pub total: u64,
    /// Units between saved states (0: only the first and when stopped).
    pub every: u64,
    /// Test hook (`--stop-after`): stop as if interrupted by SIGINT after this many units.
    pub stop_after: Option<u64>,
    /// What a saved state must match to be loaded back (rebuilding after a numeric fault).
    pub spec: state::Spec<'a, S>,
    /// The protocol.
    pub protocol: &'a Protocol<'a, S>,
}

/// How a driven run ended.
pub enum Ending {
    /// Every unit done: the checkpoint is written, the states are removed.
    Finished {
        /// The last evaluation row.
        last: EvalRow,
        /// Wall seconds of this session.
        secs: f64,
        /// Env steps of this session (all learners).
        env_steps: u64,
    },
    /// Stopped by `signal` after `done` units, with its state saved in `saved`.
    Stopped {
        /// SIGINT or SIGTERM.
        signal: i32,
        /// Units done.
        done: u64,
        /// The state folder (`None` if none could be saved).
        saved: Option<PathBuf>,
    },
    /// Stopped by `signal` during the reference evaluation, before the first state: there is
    /// nothing to resume, and what the run had written is removed ([`crate::dir::RunDir::discard`]),
    /// so the same command starts it again.
    NotStarted {
        /// SIGINT or SIGTERM.
        signal: i32,
        /// Whether the run directory itself is gone (it is kept when it existed before).
        removed: bool,
    },
}

/// Drive `job` from `state` (a fresh one, or the one saved in `saved` that a resumed run
/// loaded), writing rows to `csv`.
pub(crate) fn run<S: Saved>(
    job: &Job<'_, S>,
    mut state: S,
    csv: CsvLog,
    saved: Option<(u64, PathBuf)>,
) -> Result<Ending> {
    let start = Instant::now();
    let mut rep = RunReporter {
        csv,
        bar: bar(job.total, job.unit.name()),
        start,
        last: f64::NAN,
        dir: job.dir.to_path_buf(),
        pin: job.pin.to_vec(),
        header: job.header.clone(),
        every: job.every,
        total: job.total,
        stop_after: job.stop_after,
        saved,
        done: 0,
        stopped: None,
        bad_row: false,
    };
    rep.bar.set_position(state.done());
    let load = |d: &Path| state::load(d, &job.spec).map(|(s, _)| s);
    let steps0 = state.env_steps();
    match drive(&mut rep, &mut state, &load, job.protocol)? {
        Drove::Finished(last) => {
            // The checkpoint's writer replaces a link's target: a link put there while the run
            // trained is refused instead of written through.
            crate::error::check_owned(&job.dir.join(CHECKPOINT), "run directory")?;
            state.write_checkpoint(&job.dir.join(CHECKPOINT))?;
            state::remove_all(job.dir)?;
            let secs = start.elapsed().as_secs_f64();
            Ok(Ending::Finished { last, secs, env_steps: state.env_steps() - steps0 })
        }
        Drove::Stopped(signal) => Ok(Ending::Stopped { signal, done: state.done(), saved: rep.saved.map(|(_, d)| d) }),
    }
}

/// A progress bar on stderr over `total` units.
pub(crate) fn bar(total: u64, what: &str) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    let style = ProgressStyle::with_template(&format!(
        "{{bar:30}} {{pos}}/{{len}} {what} | {{msg}} | {{elapsed_precise}} eta {{eta}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    pb.set_style(style);
    pb
}

/// Writes rows to a CSV, drives the progress bar and saves training states.
struct RunReporter {
    csv: CsvLog,
    bar: indicatif::ProgressBar,
    /// Time of the start, for steps/s.
    start: Instant,
    /// Last evaluation mean.
    last: f64,
    /// The run directory (states go to its `state/`).
    dir: PathBuf,
    /// The config the run started from, pinned in every state.
    pin: Vec<u8>,
    /// Command and kind written into every state.
    header: Header,
    /// Units between states (0: only the first and when stopped).
    every: u64,
    /// Units of the whole run.
    total: u64,
    /// Stop as if interrupted by SIGINT after this many units.
    stop_after: Option<u64>,
    /// The newest state written (or resumed from): units done and folder.
    saved: Option<(u64, PathBuf)>,
    /// Units completed so far.
    done: u64,
    /// The signal that stopped the run.
    stopped: Option<i32>,
    /// A row that was not finite (a numeric fault found at evaluation).
    bad_row: bool,
}

impl RunReporter {
    /// Save `state` now (the CSV is fsynced first, so every row the state counts is on disk).
    fn save<S: Saved>(&mut self, state: &S) -> Result<PathBuf> {
        self.csv.sync()?;
        self.header.csv_rows = self.csv.rows();
        let dir = state::save(&self.dir, state, &self.header, &self.pin)?;
        self.saved = Some((state.done(), dir.clone()));
        Ok(dir)
    }
}

impl<S: Saved> Units<S> for RunReporter {
    fn row(&mut self, r: &EvalRow) -> chrono_meta::Result<Flow> {
        if !r.eval.mean.is_finite() {
            self.bad_row = true;
            return Err(chrono_meta::Error::NonFinite {
                what: format!("evaluation return ({})", r.eval.mean),
                place: format!("the evaluation after unit {}", r.episodes),
            });
        }
        self.csv.row(&curve_row(r).fields()).map_err(|e| chrono_meta::Error::Report(e.to_string()))?;
        self.last = r.eval.mean;
        Ok(Flow::Continue)
    }

    fn progress(&mut self, done: u64, env_steps: u64) -> Flow {
        self.done = done;
        self.bar.set_position(done);
        if done.is_multiple_of(10) {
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

    fn checkpoint(&mut self, state: &S) -> chrono_meta::Result<()> {
        // None after the last unit: the run's checkpoint is written next, and a finished run
        // keeps no states.
        let done = state.done();
        let due = self.every > 0 && done.is_multiple_of(self.every);
        if (due || self.stopped.is_some()) && done < self.total {
            self.save(state).map_err(|e| chrono_meta::Error::Report(format!("saving the training state: {e}")))?;
        }
        Ok(())
    }
}

/// A reporter that writes nothing and stops after `stop_at` units (to rebuild a state).
struct Silent {
    stop_at: u64,
}

impl<S> Units<S> for Silent {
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
    fn checkpoint(&mut self, _: &S) -> chrono_meta::Result<()> {
        Ok(())
    }
}

/// How a training call ended.
enum Drove {
    /// Every unit done; the last row.
    Finished(EvalRow),
    /// Stopped by this signal; its state is saved.
    Stopped(i32),
}

/// Run the protocol `run` from `state` with `rep` and sort out how it ended. `load` reads a
/// saved state folder back (to rebuild the state of the last finite unit after a numeric
/// fault). A fresh state (no state saved yet) is saved first, so every run can be resumed.
fn drive<S: Saved>(
    rep: &mut RunReporter,
    state: &mut S,
    load: &dyn Fn(&Path) -> Result<S>,
    run: &Protocol<'_, S>,
) -> Result<Drove> {
    if rep.saved.is_none() {
        rep.save(state)?;
    }
    rep.done = state.done();
    let result = run(state, rep);
    rep.bar.finish_and_clear();
    rep.csv.sync()?;
    match result {
        Ok(last) => match rep.stopped {
            Some(sig) if state.done() < rep.total => Ok(Drove::Stopped(sig)),
            _ => Ok(Drove::Finished(last)),
        },
        Err(e) if e.is_non_finite() => {
            // The state in memory is mid-unit. Rebuild the last finite one (the unit before the
            // fault, or before the row that was not finite) from the newest saved state: training
            // is deterministic, so replaying the units in between gives it bit for bit.
            let target = if rep.bad_row { rep.done.saturating_sub(1) } else { rep.done };
            let note = match fault_state(rep, target, load, run) {
                Ok(dir) => format!("the state of the last finite unit ({target}) is {}", dir.display()),
                Err(err) => format!("no state of the last finite unit could be written ({err})"),
            };
            Err(fault!("{e}; {note}"))
        }
        Err(e) => Err(e),
    }
}

fn fault_state<S: Saved>(
    rep: &mut RunReporter,
    target: u64,
    load: &dyn Fn(&Path) -> Result<S>,
    run: &Protocol<'_, S>,
) -> Result<PathBuf> {
    let (unit, dir) = rep.saved.clone().ok_or_else(|| fault!("no state was saved"))?;
    if unit == target {
        return Ok(dir);
    }
    let mut st = load(&dir)?;
    run(&mut st, &mut Silent { stop_at: target })?;
    if st.done() != target {
        return Err(fault!("replaying from {} reached unit {}, not {target}", dir.display(), st.done()));
    }
    rep.save(&st)
}

/// The message of a run stopped by a signal: where its state is and how to continue it.
pub fn stopped_message(signal: i32, command: &str, dir: &Path, done: u64, unit: Unit, saved: Option<&Path>) -> String {
    let at = saved.map(|p| p.display().to_string()).unwrap_or_else(|| "(none)".into());
    format!(
        "stopped by {} after {done} {}: state saved in {at}; continue with `chrono {command} --resume {}`",
        signals::name(signal),
        unit.name(),
        dir.display()
    )
}

/// The message of a run stopped before its first state ([`Ending::NotStarted`]).
pub fn not_started_message(signal: i32, dir: &Path, removed: bool) -> String {
    let gone = if removed { "is removed" } else { "is left as it was" };
    format!(
        "stopped by {} during the reference evaluation, before the run's first state: the run has no state to resume and {} {gone}; run the same command to start it again",
        signals::name(signal),
        dir.display()
    )
}

/// What a finished run's last line sets its result against: the run's own first evaluation
/// (for fine-tuning, the zero-shot return) and the scripted controller on the same evaluation
/// episodes (`references.csv`), so a number is never printed without its yardstick.
pub fn yardsticks(dir: &Path, curve: &Path, with_start: bool) -> String {
    let mut parts = Vec::new();
    if with_start {
        if let Some(first) = chrono_report::curves::Curve::read(curve).ok().and_then(|c| c.rows.first().copied()) {
            parts.push(format!("start {:.2}", first.mean_return));
        }
    }
    match crate::references::read(dir, "scripted") {
        Some(s) => parts.push(format!("scripted controller {s:.2} on the same episodes")),
        None => parts.push(format!("no {REFERENCES}")),
    }
    format!("({})", parts.join("; "))
}
