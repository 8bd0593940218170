//! What training hands the outside world: an evaluation row per `eval_every` units, progress
//! after every episode, and the whole training state after every unit (to save it). The one
//! place the library talks to a CSV writer, a progress bar or a stop flag.

use chrono_env::Flow;

use crate::error::Result;
use crate::state::TrainState;
use crate::stats::Summary;

/// One evaluation row of a learning curve.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// Training episodes (or epochs, for META) completed.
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

/// Where evaluation rows and progress go (CSV, progress bar, stop flag): the one place the
/// library talks to the outside. Returning `Flow::Stop` ends training after the current unit
/// (episode or epoch), without an extra row.
pub trait Reporter {
    /// A new evaluation row.
    fn row(&mut self, row: &EvalRow) -> Result<Flow>;
    /// Called after every training episode.
    fn progress(&mut self, _episodes: u64, _env_steps: u64) -> Flow {
        Flow::Continue
    }
    /// Called after every unit (episode or epoch), after its row if it had one, with the whole
    /// training state: a reporter that writes checkpoints saves it here when it wants to.
    fn checkpoint(&mut self, _state: &TrainState) -> Result<()> {
        Ok(())
    }
}

/// Hand `row` to the reporter (a resumed run passes none for the row it already wrote).
pub(crate) fn emit(row: EvalRow, reporter: Option<&mut dyn Reporter>) -> Result<(EvalRow, Flow)> {
    let flow = match reporter {
        Some(rep) => rep.row(&row)?,
        None => Flow::Continue,
    };
    Ok((row, flow))
}
