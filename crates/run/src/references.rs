//! The reference runs of every run: the stand-still, random and scripted policies and the
//! order-aware planner (the ceiling) on the run's own evaluation episodes, written to
//! `references.csv` beside its learning curve, so every number has its yardsticks.
use std::path::Path;

use chrono_env::{Env, OrderContext, Task};
use chrono_meta::{EvalConfig, Summary};

use crate::dir::REFERENCES;
use crate::error::{write_output, Result};
use crate::policies::{PlannerChoice, PolicyName};

/// Evaluate the reference policies with `planner`'s budget on `tasks` (each policy task by
/// task, the summaries pooled) and write `dir/references.csv`. Returns the line printed to
/// say what they scored.
pub fn write(dir: &Path, env: &mut Env, tasks: &[Task], eval: &EvalConfig, planner: &chrono_env::PlannerConfig) -> Result<String> {
    let keep = *env.task();
    let mut text = format!("{}\n", chrono_report::tables::REFERENCES_HEADER);
    let mut line = Vec::new();
    // With an inferred context, also the scripted controller that reads the inferred order:
    // what inferring the order costs a controller that otherwise knows what to do.
    let inferred = env.config().scenario.context == OrderContext::Inferred;
    let mut names = vec![PolicyName::Zero, PolicyName::Random, PolicyName::Scripted];
    if inferred {
        names.push(PolicyName::ScriptedInferred);
    }
    names.push(PolicyName::Planner);
    let choice = PlannerChoice { config: *planner, order: None };
    for name in &names {
        let mut summaries = Vec::new();
        for t in tasks {
            env.set_task(*t)?;
            let mut p = name.build(env, &choice)?;
            summaries.push(chrono_meta::evaluate(env, std::slice::from_ref(t), &mut p, eval)?);
        }
        let s = pool(&summaries);
        text.push_str(&format!("{},{:?},{:?},{:?},{}\n", name.name(), s.mean, s.ci95, s.std, s.n));
        line.push(format!("{} {:.2}", name.name(), s.mean));
    }
    env.set_task(keep)?;
    write_output(&dir.join(REFERENCES), text.as_bytes(), "run directory")?;
    Ok(format!("references on the evaluation episodes: {}", line.join(", ")))
}

/// Pool per-task summaries into one, as if all their episodes were one sample.
pub fn pool(parts: &[Summary]) -> Summary {
    let n: usize = parts.iter().map(|p| p.n).sum();
    let mean = parts.iter().map(|p| p.mean * p.n as f64).sum::<f64>() / n as f64;
    let ss: f64 =
        parts.iter().map(|p| (p.n as f64 - 1.0) * p.std * p.std + p.n as f64 * (p.mean - mean) * (p.mean - mean)).sum();
    let std = if n > 1 { (ss / (n as f64 - 1.0)).sqrt() } else { 0.0 };
    let ci95 = if n > 1 { chrono_meta::stats::t975(n - 1) * std / (n as f64).sqrt() } else { 0.0 };
    Summary { n, mean, std, ci95 }
}

/// The return of reference `name` in the run in `dir`, if its references.csv has it.
pub fn read(dir: &Path, name: &str) -> Option<f64> {
    let rows = chrono_report::read_references(dir.join(REFERENCES)).ok()?;
    rows.into_iter().find(|r| r.policy == name).map(|r| r.mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pooling_equals_summarizing_all_episodes_at_once() {
        let a = [1.0, 2.0, 4.0, -1.0];
        let b = [3.0, 0.5, 2.5, 7.0];
        let all: Vec<f64> = a.iter().chain(&b).copied().collect();
        let p = pool(&[chrono_meta::summarize(&a), chrono_meta::summarize(&b)]);
        let s = chrono_meta::summarize(&all);
        assert_eq!(p.n, s.n);
        assert!((p.mean - s.mean).abs() < 1e-12 && (p.std - s.std).abs() < 1e-12 && (p.ci95 - s.ci95).abs() < 1e-12);
    }
}
