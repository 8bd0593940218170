//! What training hands the outside world: an evaluation row per `eval_every` units, progress
//! after every unit, and the whole training state after every unit (to save it). The one place
//! a protocol talks to a CSV writer, a progress bar or a stop flag, for every learner: chrono-run's
//! driver implements [`Units`] once and every protocol of every learner reports through it.

use chrono_env::Flow;

use crate::error::{Error, Result};
use crate::stats::Summary;

/// One evaluation row of a learning curve.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// Units (episodes, epochs or PPO iterations) completed.
    pub episodes: u64,
    /// Env steps taken by training so far.
    pub env_steps: u64,
    /// Gradient updates (of all agents) so far.
    pub updates: u64,
    /// Wall-clock seconds since the start of training.
    pub wall_s: f64,
    /// Team return on the fixed evaluation episodes.
    pub eval: Summary,
}

/// Where a protocol reports, after every unit: its progress, an evaluation row when one is
/// due, then the whole state `S` (a reporter that saves states does it here when due or
/// stopping). `Flow::Stop` from `row` or `progress` ends the run after the current unit,
/// without an extra row.
pub trait Units<S> {
    /// A new evaluation row.
    fn row(&mut self, row: &EvalRow) -> Result<Flow>;
    /// Units done and env steps so far.
    fn progress(&mut self, _done: u64, _env_steps: u64) -> Flow {
        Flow::Continue
    }
    /// The state after a unit, after its row if it had one.
    fn checkpoint(&mut self, _state: &S) -> Result<()> {
        Ok(())
    }
}

/// What a protocol reports after each unit: its progress, then the row every `eval_every` units
/// and at the last of `units` (`row` evaluates it; `last` keeps the newest). A stop adds no row
/// of its own, so a resumed run reports exactly the rows of an uninterrupted one. The flow to go
/// on with: a stop from the progress or from writing the row.
pub fn report_unit<S, E: From<Error>>(
    rep: &mut dyn Units<S>,
    (done, env_steps): (u64, u64),
    (eval_every, units): (u64, u64),
    last: &mut EvalRow,
    row: impl FnOnce() -> std::result::Result<EvalRow, E>,
) -> std::result::Result<Flow, E> {
    let mut flow = rep.progress(done, env_steps);
    if done.is_multiple_of(eval_every) || done == units {
        *last = row()?;
        let f = rep.row(last)?;
        if flow == Flow::Continue {
            flow = f;
        }
    }
    Ok(flow)
}
