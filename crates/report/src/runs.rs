//! The input of a table: the seeds (run curves) of each method on one test task, with the
//! task's reference policies, and the per-seed values at one fine-tuning step.

use crate::curves::{check_same_grid, Curve};
use crate::error::{Error, Result};
use crate::references::ReferenceRow;

/// The seeds of one method on one task.
#[derive(Debug, Clone)]
pub struct MethodRuns {
    /// Method name as it should appear in the table ("META", "DR", "RANDOM").
    pub method: String,
    /// One fine-tuning curve per seed (`eval-task<T>.csv` of each run).
    pub seeds: Vec<Curve>,
}

/// Everything one table is made from.
#[derive(Debug, Clone)]
pub struct TaskRuns {
    /// Test task number (4 or 5 in the paper's protocol).
    pub task: usize,
    /// Methods in row order.
    pub methods: Vec<MethodRuns>,
    /// Reference policies evaluated on the same episodes, rendered under the table (may be empty).
    pub references: Vec<ReferenceRow>,
}

/// Per-seed returns of a method at exactly `step` env steps.
pub fn values_at(runs: &MethodRuns, step: u64) -> Result<Vec<f64>> {
    if runs.seeds.is_empty() {
        return Err(Error::NoRuns(runs.method.clone()));
    }
    check_same_grid(&runs.seeds)?;
    runs.seeds
        .iter()
        .map(|c| {
            c.at_env_steps(step).map(|r| r.mean_return).ok_or_else(|| Error::MissingStep {
                method: runs.method.clone(),
                step,
                grid: c.grid_summary(),
            })
        })
        .collect()
}
