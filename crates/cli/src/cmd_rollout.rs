//! `chrono rollout`: play episodes and write a per-step trace.
use std::io::Write;
use std::path::PathBuf;

use anyhow::Result;
pub use chrono_env::rollout::rollout_rngs;
use chrono_env::{
    Env, EnvConfig, Flow, Observer, OrderContext, PlannerConfig, Policy, RandomPolicy, Rollout, ScenarioParams,
    ScriptedPolicy, Task, Transition, ZeroPolicy,
};

use crate::atomic;
use crate::signals;
use crate::usage::{arg_error, checkpoint_error, Usage};

/// Arguments of `chrono rollout`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task index in the catalogue (`chrono tasks` lists them).
    #[arg(long)]
    task: usize,
    /// Seed of the episode resets and of the policy's random draws.
    #[arg(long)]
    seed: u64,
    /// Number of episodes.
    #[arg(long, default_value_t = 1)]
    episodes: usize,
    /// random, zero, scripted, scripted-inferred (needs --context inferred), planner (the
    /// order-aware planner, an oracle of the dynamics; budget in --planner-*), or the path of a
    /// trained checkpoint.
    #[arg(long, default_value = "random")]
    policy: String,
    #[command(flatten)]
    planner: PlannerArgs,
    /// --policy planner: the order (task index) it plans for; default --task. Another order is
    /// the planner planning for the wrong order.
    #[arg(long, value_name = "TASK")]
    planner_task: Option<usize>,
    /// Coefficient of the order penalty (>= 0).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    beta: f64,
    /// Number of agents (2..=8).
    #[arg(long, default_value_t = 3)]
    agents: usize,
    /// What the observation says about the order: none (the paper's), inferred or oracle
    /// (a checkpoint must be played with the context it was trained with).
    #[arg(long, default_value = "none")]
    context: String,
    /// Append the direction to each agent's own landmark to its observation (as trained).
    #[arg(long)]
    goal_direction: bool,
    /// Trace CSV to write.
    #[arg(long)]
    out: PathBuf,
}

/// The planner's budget and order on the command line (`--policy planner`); unset values are
/// [`PlannerConfig::default`]'s.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct PlannerArgs {
    /// --policy planner: candidate action sequences per CEM round (1..=65536).
    #[arg(long, value_name = "N")]
    planner_samples: Option<usize>,
    /// --policy planner: steps planned ahead, cut at the episode's end (1..=1000).
    #[arg(long, value_name = "STEPS")]
    planner_horizon: Option<usize>,
    /// --policy planner: CEM rounds per step (1..=100).
    #[arg(long, value_name = "N")]
    planner_iterations: Option<usize>,
    /// --policy planner: best candidates the sampling is refit to (1..=samples; default the
    /// default's, at most --planner-samples).
    #[arg(long, value_name = "N")]
    planner_elites: Option<usize>,
    /// --policy planner: spread of the sampling at the start of each step, in (0, 2].
    #[arg(long, value_name = "STD")]
    planner_init_std: Option<f64>,
}

impl PlannerArgs {
    /// The budget these flags give, validated; an error names the flag.
    pub fn config(&self) -> Result<PlannerConfig> {
        let d = PlannerConfig::default();
        let samples = self.planner_samples.unwrap_or(d.samples);
        let c = PlannerConfig {
            samples,
            horizon: self.planner_horizon.unwrap_or(d.horizon),
            iterations: self.planner_iterations.unwrap_or(d.iterations),
            elites: self.planner_elites.unwrap_or(d.elites.min(samples)),
            init_std: self.planner_init_std.unwrap_or(d.init_std),
        };
        c.validate().map_err(|e| {
            let key = e.to_string().split(" = ").next().unwrap_or("").to_string();
            arg_error(&format!("planner-{key}"), e)
        })?;
        Ok(c)
    }

    /// The budget, and the order `planner_task` (`--planner-task`) in worlds of `agents` agents.
    pub fn choice(&self, agents: usize, planner_task: Option<usize>) -> Result<PlannerChoice> {
        let order = match planner_task {
            Some(t) => Some(Task::from_index(agents, t).map_err(|e| arg_error("planner-task", e))?),
            None => None,
        };
        Ok(PlannerChoice { config: self.config()?, order })
    }
}

/// What `--policy planner` builds: its budget, and the order it plans for (`None`: the world's).
#[derive(Debug, Clone, Copy, Default)]
pub struct PlannerChoice {
    /// The budget.
    pub config: PlannerConfig,
    /// The order planned for; `None` plans for the order the world scores.
    pub order: Option<Task>,
}

/// Build a world for `--agents`, `--beta`, `--task`, naming the flag at fault.
pub fn build_env(agents: usize, beta: f64, context: &str, goal_direction: bool, task: usize) -> Result<Env> {
    chrono_env::task::check_agents("agents", agents).map_err(|e| arg_error("agents", e))?;
    let t = Task::from_index(agents, task).map_err(|e| arg_error("task", e))?;
    let context = OrderContext::parse(context).map_err(|e| arg_error("context", e))?;
    let sp = ScenarioParams { n_agents: agents, beta, context, goal_direction, ..Default::default() };
    sp.validate().map_err(|e| {
        let name = e.to_string().split(" = ").next().unwrap_or("").to_string();
        arg_error(&name, e)
    })?;
    EnvConfig { scenario: sp, ..Default::default() }.init(t).map_err(|e| Usage(e.to_string()).into())
}

/// Writes the trace rows `episode,step,entity,x,y,vx,vy,ax,ay,reward`.
struct Trace<W: Write> {
    out: W,
    episode: usize,
    err: Option<std::io::Error>,
}

impl<W: Write> Trace<W> {
    fn row(&mut self, r: std::fmt::Arguments<'_>) {
        if self.err.is_none() {
            if let Err(e) = self.out.write_fmt(r) {
                self.err = Some(e);
            }
        }
    }
}

// `{:?}` prints the shortest decimal that parses back to the same f64.
impl<W: Write, P> Observer<P> for Trace<W> {
    fn on_reset(&mut self, env: &Env) {
        let (s, e) = (env.state(), self.episode);
        for i in 0..s.n {
            self.row(format_args!("{e},0,agent{i},{:?},{:?},{:?},{:?},,,\n", s.px[i], s.py[i], s.vx[i], s.vy[i]));
        }
        for k in 0..s.n {
            self.row(format_args!("{e},0,landmark{k},{:?},{:?},,,,,\n", s.lx[k], s.ly[k]));
        }
    }
    fn on_step(&mut self, t: &Transition<'_>, _: &mut P) -> Flow {
        let (s, e) = (t.state, self.episode);
        for i in 0..s.n {
            self.row(format_args!(
                "{e},{},agent{i},{:?},{:?},{:?},{:?},{:?},{:?},{:?}\n",
                t.step,
                s.px[i],
                s.py[i],
                s.vx[i],
                s.vy[i],
                t.actions[2 * i],
                t.actions[2 * i + 1],
                t.rewards[i]
            ));
        }
        if t.done {
            self.episode += 1;
        }
        Flow::Continue
    }
}

/// A policy named on the command line, for `env` (its task, beta and observation); `planner`
/// is what `planner` builds.
pub fn named_policy(name: &str, env: &Env, planner: &PlannerChoice) -> Result<Box<dyn Policy>> {
    let task = *env.task();
    let beta = env.config().scenario.beta;
    let context = env.config().scenario.context;
    Ok(match name {
        "random" => Box::new(RandomPolicy),
        "zero" => Box::new(ZeroPolicy),
        "scripted" => Box::new(ScriptedPolicy::new(task, beta)),
        "planner" => Box::new(planner.config.init(env.config(), planner.order.unwrap_or(task))?),
        "scripted-inferred" => {
            if context != OrderContext::Inferred {
                return Err(Usage(format!(
                    "--policy scripted-inferred: reads the inferred order, needs --context inferred (got {})",
                    context.name()
                ))
                .into());
            }
            Box::new(ScriptedPolicy::order_free(task, &env.config().scenario)?)
        }
        path if std::path::Path::new(path).is_file() => {
            let (n, d, h) = chrono_maddpg::read_dims(path).map_err(|e| checkpoint_error("--policy", e))?;
            if n != task.n_agents() {
                return Err(Usage(format!(
                    "--policy {path}: the checkpoint has {n} agents, the rollout {} (use --agents {n})",
                    task.n_agents()
                ))
                .into());
            }
            if d != env.obs_dim() {
                let with = |context, goal_direction| {
                    ScenarioParams { n_agents: n, context, goal_direction, ..Default::default() }.obs_dim()
                };
                let fits = [
                    (OrderContext::None, false, "--context none"),
                    (OrderContext::Inferred, false, "--context inferred or oracle"),
                    (OrderContext::None, true, "--context none --goal-direction"),
                    (OrderContext::Inferred, true, "--context inferred or oracle --goal-direction"),
                ]
                .into_iter()
                .find(|&(c, g, _)| with(c, g) == d)
                .map_or("no observation of this build", |(_, _, flags)| flags);
                return Err(Usage(format!(
                    "--policy {path}: the checkpoint's actors read {d} floats per agent, this rollout's \
                     observation has {} (--context {}); the checkpoint fits {fits}",
                    env.obs_dim(),
                    context.name()
                ))
                .into());
            }
            let mut p =
                chrono_maddpg::Checkpoint::load_actors(path, n, d, h).map_err(|e| checkpoint_error("--policy", e))?;
            p.set_noise_std(0.0);
            Box::new(p)
        }
        other => {
            return Err(Usage(format!(
                "--policy {other}: must be random, zero, scripted, scripted-inferred, planner or a checkpoint file (none found at that path)"
            ))
            .into())
        }
    })
}

/// Run `chrono rollout`.
pub fn run(a: Args) -> Result<()> {
    let mut env = build_env(a.agents, a.beta, &a.context, a.goal_direction, a.task)?;
    if a.episodes == 0 {
        return Err(Usage("--episodes 0: must be at least 1".into()).into());
    }
    let mut policy = named_policy(&a.policy, &env, &a.planner.choice(a.agents, a.planner_task)?)?;
    // SIGINT / SIGTERM end the rollout between episodes, through the normal path out, so the
    // partial trace (a temp file beside --out) is removed and --out is left as it was.
    signals::install();
    let mut file = atomic::create(&a.out, "--out")?;
    let (mut env_rng, mut policy_rng) = rollout_rngs(a.seed);
    let mut trace = Trace { out: file.writer(), episode: 0, err: None };
    trace.row(format_args!("episode,step,entity,x,y,vx,vy,ax,ay,reward\n"));
    let mut ro = Rollout::new(&env);
    let mut total = 0.0;
    for k in 0..a.episodes {
        if let Some(sig) = signals::received() {
            drop(trace);
            drop(file);
            eprintln!("stopped by {} after {k} episodes; --out {} not written", signals::name(sig), a.out.display());
            std::process::exit(signals::exit_code(sig));
        }
        total += ro.episode(&mut env, &mut policy, &mut trace, &mut env_rng, &mut policy_rng).team_return;
        if trace.err.is_some() {
            break;
        }
    }
    if let Some(e) = trace.err.take() {
        return Err(anyhow::anyhow!("--out {}: write: {e}", a.out.display()));
    }
    atomic::commit(file, "--out")?;
    println!(
        "{} episodes of task {} ({} policy, beta {}): mean team return {:.4}; trace in {}",
        a.episodes,
        a.task,
        a.policy,
        a.beta,
        total / a.episodes as f64,
        a.out.display()
    );
    Ok(())
}
