//! Dev probe: what inferring the order costs the scripted controller, on the evaluation episodes.
//! probe_context AGENTS BETA TASK...   (scripted with the true order vs order-free on the inferred context)
use chrono_env::{EnvConfig, OrderContext, ScenarioParams, ScriptedPolicy, Task};
use chrono_meta::{evaluate, EvalConfig};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a[1].parse().unwrap();
    let beta: f64 = a[2].parse().unwrap();
    for t in &a[3..] {
        let task = Task::from_index(n, t.parse().unwrap()).unwrap();
        let mut line = format!("task {t} beta {beta}:");
        for (name, ctx, free) in [
            ("order", OrderContext::None, false),
            ("inferred", OrderContext::Inferred, true),
            ("oracle", OrderContext::Oracle, true),
        ] {
            let scenario = ScenarioParams { n_agents: n, beta, context: ctx, ..Default::default() };
            let cfg = EnvConfig { scenario, ..Default::default() };
            let mut env = cfg.init(task).unwrap();
            let mut p = if free {
                ScriptedPolicy::order_free(task, &scenario).unwrap()
            } else {
                ScriptedPolicy::new(task, beta)
            };
            let s = evaluate(&mut env, &[task], &mut p, &EvalConfig::default()).unwrap();
            line += &format!(" {name} {:.2}", s.mean);
        }
        println!("{line}");
    }
}
