//! Render one episode of the scripted policy: `cargo run --release -p chrono-render --example
//! render_episode -- TASK SEED AGENTS OUT.svg|OUT.gif` (the `chrono render` command does the
//! same for any policy).
use chrono_env::{EnvConfig, ScenarioParams, ScriptedPolicy, Task};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [task, seed, agents, out] = &args[..] else {
        return Err("usage: render_episode TASK SEED AGENTS OUT.svg|OUT.gif".into());
    };
    let (t, seed, n): (usize, u64, usize) = (task.parse()?, seed.parse()?, agents.parse()?);
    let task = Task::from_index(n, t)?;
    let cfg = EnvConfig { scenario: ScenarioParams { n_agents: n, ..Default::default() }, ..Default::default() };
    let mut env = cfg.init(task)?;
    let mut policy = ScriptedPolicy::new(task, 1.0);
    let mut env_rng = ChaCha8Rng::seed_from_u64(seed);
    let mut policy_rng = ChaCha8Rng::seed_from_u64(seed);
    policy_rng.set_stream(1);
    let mut ep = chrono_render::Episode::record(&mut env, &mut policy, &mut env_rng, &mut policy_rng)?;
    ep.title = format!("task {t} · scripted · seed {seed}");
    let style = chrono_render::Style::default();
    if out.ends_with(".gif") {
        chrono_render::render_gif(&ep, &style, std::path::Path::new(out))?;
    } else {
        std::fs::write(out, chrono_render::render_svg(&ep, &style))?;
    }
    Ok(())
}
