//! The reference runs of every run: the stand-still, random and scripted policies and the
//! order-aware planner (the ceiling) on the run's own evaluation episodes, written to
//! `references.csv` beside its learning curve, so every number has its yardsticks.
use std::path::Path;

use chrono_env::{Env, OrderContext, Task};
use chrono_meta::EvalConfig;

use crate::dir::REFERENCES;
use crate::error::{write_owned, Result};
use crate::policies::{PlannerChoice, PolicyName};
use crate::signals;

/// How the reference evaluation of a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum References {
    /// `references.csv` written; the line that says what the policies scored.
    Written(String),
    /// Stopped by this signal before an episode: nothing written.
    Stopped(i32),
}

/// A reference's name in the line [`write`] returns: its policy id, but uniform random actions
/// say so, so that they do not read as the RANDOM baseline (fine-tuned from random init).
fn line_label(name: &PolicyName) -> String {
    match name {
        PolicyName::Random => "random actions".into(),
        other => other.name(),
    }
}

/// Evaluate the reference policies with `planner`'s budget on `tasks` (each policy task by
/// task, the summaries pooled) and write `dir/references.csv`.
///
/// A signal ([`signals::received`]) ends the evaluation after the current episode and writes
/// nothing ([`References::Stopped`]): at `eval.episodes = 20000` it takes minutes, and a stop
/// must not wait for it. The run has no state yet then; its caller says so.
pub fn write(
    dir: &Path,
    env: &mut Env,
    tasks: &[Task],
    eval: &EvalConfig,
    planner: &chrono_env::PlannerConfig,
) -> Result<References> {
    let keep = *env.task();
    let mut text = format!("{}\n", chrono_report::REFERENCES_HEADER);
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
    let mut stop = || signals::received().is_some();
    for name in &names {
        let mut summaries = Vec::new();
        for t in tasks {
            env.set_task(*t)?;
            let mut p = name.build(env, &choice)?;
            match chrono_meta::evaluate_until(env, std::slice::from_ref(t), &mut p, eval, &mut stop)? {
                Some(s) => summaries.push(s),
                None => {
                    env.set_task(keep)?;
                    return Ok(References::Stopped(signals::received().unwrap_or(signals::SIGINT)));
                }
            }
        }
        // Pooled as if all the tasks' episodes were one sample.
        let s = chrono_meta::stats::pool(&summaries, chrono_meta::stats::Quantile::Table)
            .map_err(chrono_meta::Error::from)?;
        text.push_str(&format!("{},{:?},{:?},{:?},{}\n", name.name(), s.mean, s.ci95, s.std, s.n));
        line.push(format!("{} {:.2}", line_label(name), s.mean));
    }
    env.set_task(keep)?;
    write_owned(&dir.join(REFERENCES), text.as_bytes(), "run directory")?;
    Ok(References::Written(format!("references on the evaluation episodes: {}", line.join(", "))))
}

/// The return of reference `name` in the run in `dir`, if its references.csv has it.
pub fn read(dir: &Path, name: &str) -> Option<f64> {
    let rows = chrono_report::read_references(dir.join(REFERENCES)).ok()?;
    rows.into_iter().find(|r| r.policy == name).map(|r| r.mean)
}
