//! The one protocol layer: the unit loop of single-task training and fine-tuning
//! ([`run_units`]) and the epoch loop of META / DR pre-training with its threaded inner loops
//! ([`run_epochs`]), each written once against what a learner brings ([`UnitLearner`],
//! [`EpochLearner`]). MADDPG (this crate's [`crate::Learner`]) and MAPPO (chrono-run's MAPPO
//! states) implement them; what a unit is (an episode of one world, a PPO iteration of a
//! batch of worlds), how a policy is scored and what a state holds are the learner's, while the
//! order of things (the first row, the task draws, the Reptile step, progress, rows, wall time,
//! checkpoints, the thread split) is the protocol's, the same for every learner.

use std::time::Instant;

use chrono_env::Flow;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::evaluate::EvalConfig;
use crate::reporter::{report_unit, EvalRow, Units};
use crate::reptile::{EpsSchedule, Form};

/// A learner's training state as single-task training and fine-tuning drive it, one unit at a
/// time.
pub trait UnitLearner {
    /// The learner's error; the protocol's own errors convert into it.
    type Error: From<Error>;
    /// What the reporter is handed after every unit (the state a run saves).
    type State;
    /// Units done.
    fn done(&self) -> u64;
    /// Env steps of this training so far (for progress).
    fn env_steps(&self) -> u64;
    /// Wall seconds of training before this session.
    fn wall_s(&self) -> f64;
    /// Record the wall seconds of training so far.
    fn set_wall_s(&mut self, secs: f64);
    /// Train one unit of a run of `units`; [`UnitLearner::done`] grows by one.
    fn unit(&mut self, units: u64) -> std::result::Result<(), Self::Error>;
    /// The evaluation row of the current policy, `wall_s` into training.
    fn row(&mut self, wall_s: f64) -> std::result::Result<EvalRow, Self::Error>;
    /// The state to report.
    fn state(&self) -> &Self::State;
}

/// Continue `l` until `units` are done or the reporter says stop. A fresh state (none done)
/// reports a row before training; a resumed one continues after its last unit, so the rows it
/// reports are exactly those an uninterrupted run would have reported from there. After every
/// unit the reporter gets [`Units::progress`], the row (every `eval_every` units and at the
/// end) and then [`Units::checkpoint`] with the state. Returns the last row.
pub fn run_units<L: UnitLearner>(
    l: &mut L,
    units: u64,
    eval_every: u64,
    rep: &mut dyn Units<L::State>,
) -> std::result::Result<EvalRow, L::Error> {
    let start = Instant::now();
    let wall0 = l.wall_s();
    let mut last = l.row(wall0)?;
    // Resumed: the row of this unit is already out; it is only the return value.
    let mut flow = if l.done() > 0 { Flow::Continue } else { rep.row(&last)? };
    while flow == Flow::Continue && l.done() < units {
        l.unit(units)?;
        let at = (l.done(), l.env_steps());
        flow = report_unit(rep, at, (eval_every, units), &mut last, || l.row(wall0 + start.elapsed().as_secs_f64()))?;
        l.set_wall_s(wall0 + start.elapsed().as_secs_f64());
        rep.checkpoint(l.state())?;
    }
    Ok(last)
}

/// Which pre-training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Reptile-MADDPG.
    Meta,
    /// Domain randomization: one MADDPG on episodes of the sampled tasks.
    Dr,
}

/// What a task's inner loop starts from, besides theta's online weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TargetMode {
    /// Target networks are meta-parameters too: each inner loop starts from theta's targets and
    /// Reptile moves theta's targets like its weights.
    Reptile,
    /// Each task keeps its own target networks across epochs (like its replay buffer).
    PerTask,
}

/// What happens to the Adam moments between inner loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OptimizerMode {
    /// Each task keeps its own Adam moments across epochs.
    PerTask,
    /// Zero moments at the start of every inner loop.
    Fresh,
}

/// The pre-training protocol. A TOML `[pretrain]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default, rename_all = "kebab-case")]
pub struct PretrainConfig {
    /// Epochs. Default 10,000 (paper 4.3).
    pub epochs: u64,
    /// Tasks drawn (without replacement) per epoch. Default 3 (paper 4.3).
    pub tasks_per_epoch: usize,
    /// Exploring episodes (with their updates) per chosen task per epoch: META's inner loop
    /// length, and DR's episodes per chosen task so both see the same data. Default 1 (paper
    /// Algorithm 1: one trajectory per task). Reptile with more inner steps is further from
    /// plain joint training (Nichol et al. 2018, section 5); keep epochs x this constant to keep
    /// the env-step budget.
    pub inner_episodes: u64,
    /// Epochs between evaluation rows (one is also written before training). Default 25 (paper 4.3).
    pub eval_every: u64,
    /// META: eq. 11's sum or the Reptile code's mean. Default sum (the paper).
    pub form: Form,
    /// META: the meta step size, annealed linearly over the epochs.
    pub eps: EpsSchedule,
    /// META: target networks between inner loops. Default reptile.
    pub targets: TargetMode,
    /// META: Adam moments between inner loops. Default per-task.
    pub optimizer: OptimizerMode,
    /// META: threads running an epoch's inner loops (they are independent given theta).
    /// 0 = one per inner loop. Results do not depend on it. Default 0.
    pub threads: usize,
    /// Epochs between saved training states (`chrono train --resume`); 0 = none but the first
    /// and the one written when stopped. Default 1000 (a META state holds four replay buffers:
    /// 350 MB at the end of the paper's 10,000 epochs).
    pub checkpoint_every: u64,
}

impl Default for PretrainConfig {
    fn default() -> Self {
        PretrainConfig {
            epochs: 10_000,
            tasks_per_epoch: 3,
            inner_episodes: 1,
            eval_every: 25,
            form: Form::Sum,
            eps: EpsSchedule { start: 0.3, end: 0.0 },
            targets: TargetMode::Reptile,
            optimizer: OptimizerMode::PerTask,
            threads: 0,
            checkpoint_every: 1000,
        }
    }
}

impl PretrainConfig {
    /// Check the values against the number of training tasks.
    pub fn validate(&self, n_train: usize) -> Result<()> {
        check(self.epochs >= 1, "pretrain.epochs", self.epochs, "must be at least 1")?;
        check(
            (1..=n_train).contains(&self.tasks_per_epoch),
            "pretrain.tasks-per-epoch",
            self.tasks_per_epoch,
            format!("must be between 1 and {n_train} (the number of training tasks)"),
        )?;
        check(self.eval_every >= 1, "pretrain.eval-every", self.eval_every, "must be at least 1")?;
        check(
            (1..=1000).contains(&self.inner_episodes),
            "pretrain.inner-episodes",
            self.inner_episodes,
            "must be between 1 and 1000",
        )?;
        for (f, v) in [("pretrain.eps.start", self.eps.start), ("pretrain.eps.end", self.eps.end)] {
            check(v.is_finite() && (0.0..=10.0).contains(&v), f, v, "must be between 0 and 10")?;
        }
        check(self.threads <= 64, "pretrain.threads", self.threads, "must be between 0 and 64")
    }
}

/// `k` distinct indices of `0..n` (partial Fisher-Yates, from the task stream): the tasks of
/// one pre-training epoch, for every learner's pre-training.
pub fn sample_tasks(n: usize, k: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx
}

/// One inner loop of a META epoch: one training task's learner on that task's worlds, with its
/// own streams, so that loops run on any thread in any order with the same result.
pub trait InnerLoop {
    /// The learner's error.
    type Error;
    /// Train the loop's units; the env steps they took.
    fn run(&mut self) -> std::result::Result<u64, Self::Error>;
}

/// A learner's pre-training state as META and DR drive it, one epoch at a time.
pub trait EpochLearner {
    /// The learner's error; the protocol's own errors convert into it.
    type Error: From<Error> + Send;
    /// What the reporter is handed after every epoch (the state a run saves).
    type State;
    /// One chosen task's inner loop, lent to a thread.
    type Inner<'a>: InnerLoop<Error = Self::Error> + Send
    where
        Self: 'a;
    /// Training tasks.
    fn n_tasks(&self) -> usize;
    /// Learners of the inner loops the state holds (META: one per task, DR: one).
    fn n_learners(&self) -> usize;
    /// Epochs done.
    fn done(&self) -> u64;
    /// Record `epochs` done.
    fn set_done(&mut self, epochs: u64);
    /// Env steps of all inner loops so far.
    fn env_steps(&self) -> u64;
    /// Add the env steps of an epoch's inner loops (a learner that counts them in its learners
    /// ignores it).
    fn add_env_steps(&mut self, steps: u64);
    /// Wall seconds of training before this session.
    fn wall_s(&self) -> f64;
    /// Record the wall seconds of training so far.
    fn set_wall_s(&mut self, secs: f64);
    /// The task stream, which draws every epoch's tasks.
    fn task_stream(&mut self) -> &mut ChaCha8Rng;
    /// The evaluation row of theta, `wall_s` into training.
    fn row(&mut self, wall_s: f64) -> std::result::Result<EvalRow, Self::Error>;
    /// DR: the one learner trains on each of `chosen` in turn, and theta becomes a copy of it;
    /// the env steps it took.
    fn dr_epoch(&mut self, chosen: &[usize], epoch: u64) -> std::result::Result<u64, Self::Error>;
    /// META: task `t`'s learner starts its inner loop of `epoch` from theta.
    fn start_inner(&mut self, t: usize, epoch: u64) -> std::result::Result<(), Self::Error>;
    /// META: the inner loops of `chosen`, in task order.
    fn inner_loops(&mut self, chosen: &[usize]) -> Vec<Self::Inner<'_>>;
    /// META: theta moves towards the chosen learners' results (Reptile, eq. 11).
    fn meta_step(&mut self, chosen: &[usize], eps: f64, form: Form);
    /// The meta parameters, flat.
    fn theta(&self) -> &[f32];
    /// The name of theta's parameter `k` (for a non-finite weight).
    fn weight_name(&self, k: usize) -> String;
    /// The state to report.
    fn state(&self) -> &Self::State;
}

/// What errors call this protocol.
const PRETRAINING: &str = "pre-training";

/// Continue the pre-training `l` (fresh or loaded) until `cfg.epochs` are done or the reporter
/// says stop. Every epoch draws `cfg.tasks-per-epoch` training tasks without replacement from
/// the task stream; DR trains its one learner on them, META starts every chosen task's inner
/// loop from theta, runs them on up to `cfg.threads` threads and moves theta towards their
/// results. Rows, progress and checkpoints as [`run_units`], per epoch. Returns the last row.
pub fn run_epochs<L: EpochLearner>(
    l: &mut L,
    method: Method,
    cfg: &PretrainConfig,
    eval: &EvalConfig,
    rep: &mut dyn Units<L::State>,
) -> std::result::Result<EvalRow, L::Error> {
    let n_tasks = l.n_tasks();
    cfg.validate(n_tasks)?;
    eval.validate()?;
    let want = match method {
        Method::Meta => n_tasks,
        Method::Dr => 1,
    };
    if l.n_learners() != want {
        return Err(Error::Report(format!(
            "a {method:?} {PRETRAINING} on {n_tasks} tasks has {want} learners, this state has {}",
            l.n_learners()
        ))
        .into());
    }
    let start = Instant::now();
    let wall0 = l.wall_s();
    let mut last = l.row(wall0)?;
    // Resumed: the row of this epoch is already out; it is only the return value.
    let mut flow = if l.done() > 0 { Flow::Continue } else { rep.row(&last)? };
    while flow == Flow::Continue && l.done() < cfg.epochs {
        let epoch = l.done();
        let chosen = sample_tasks(n_tasks, cfg.tasks_per_epoch, l.task_stream());
        let steps = match method {
            Method::Dr => l.dr_epoch(&chosen, epoch)?,
            Method::Meta => {
                for &t in &chosen {
                    l.start_inner(t, epoch)?;
                }
                let steps = run_inner_loops(l.inner_loops(&chosen), cfg.threads)?;
                l.meta_step(&chosen, cfg.eps.at(epoch, cfg.epochs), cfg.form);
                if let Some(k) = l.theta().iter().position(|w| !w.is_finite()) {
                    let what = format!("meta {}", l.weight_name(k));
                    return Err(Error::NonFinite { what, place: format!("epoch {epoch}") }.into());
                }
                steps
            }
        };
        l.add_env_steps(steps);
        l.set_done(epoch + 1);
        let at = (l.done(), l.env_steps());
        flow = report_unit(rep, at, (cfg.eval_every, cfg.epochs), &mut last, || {
            l.row(wall0 + start.elapsed().as_secs_f64())
        })?;
        l.set_wall_s(wall0 + start.elapsed().as_secs_f64());
        rep.checkpoint(l.state())?;
    }
    Ok(last)
}

/// Run `work` on up to `threads` threads (0: one per loop), in contiguous groups of loops; the
/// env steps of all. The loops are independent, so the result is the same for any thread count.
pub fn run_inner_loops<W: InnerLoop + Send>(mut work: Vec<W>, threads: usize) -> std::result::Result<u64, W::Error>
where
    W::Error: From<Error> + Send,
{
    let threads = if threads == 0 { work.len() } else { threads.min(work.len()) };
    let run = |group: &mut [W]| group.iter_mut().try_fold(0, |n, w| Ok(n + w.run()?));
    if threads <= 1 {
        return run(&mut work);
    }
    let per = work.len().div_ceil(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = work.chunks_mut(per).map(|group| scope.spawn(move || run(group))).collect();
        handles.into_iter().try_fold(0, |n, h| {
            let steps =
                h.join().map_err(|_| W::Error::from(Error::Report("an inner loop's thread panicked".into())))??;
            Ok(n + steps)
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An inner loop that counts its runs, or fails.
    struct Count<'a>(&'a mut u64, bool);

    impl InnerLoop for Count<'_> {
        type Error = Error;
        fn run(&mut self) -> Result<u64> {
            if self.1 {
                return Err(Error::Report("failed".into()));
            }
            *self.0 += 1;
            Ok(10)
        }
    }

    #[test]
    fn inner_loops_run_once_each_on_any_thread_count() {
        for threads in [0, 1, 2, 3, 7] {
            let mut counts = [0u64; 5];
            let work: Vec<Count> = counts.iter_mut().map(|c| Count(c, false)).collect();
            assert_eq!(run_inner_loops(work, threads).unwrap(), 50);
            assert_eq!(counts, [1; 5], "{threads} threads");
        }
    }

    #[test]
    fn a_failing_inner_loop_fails_the_epoch_on_any_thread_count() {
        for threads in [1, 2] {
            let mut counts = [0u64; 3];
            let work: Vec<Count> = counts.iter_mut().enumerate().map(|(i, c)| Count(c, i == 2)).collect();
            assert!(run_inner_loops(work, threads).unwrap_err().to_string().contains("failed"));
        }
    }
}
