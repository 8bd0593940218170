//! The document `tables.md`: one table per test task (heading, caption, cells beside the
//! paper's, IQM, Welch's test, adaptation and reference tables), then the IQM over all tasks.

use crate::adaptation::render_adaptation;
use crate::error::Result;
use crate::markdown::{fmt_p, fmt_summary, thousands};
use crate::normalized::score_ends;
use crate::paper::paper_table;
use crate::references::render_reference_rows;
use crate::runs::{values_at, TaskRuns};
use crate::stats;
use crate::tables::{bootstrap_rng, compute_table, last_step, MethodRow, TableSpec, TaskTable};
use std::fmt::Write as _;

/// What the paper's RANDOM is, said wherever a table has its row: fine-tuning from random initial
/// weights, which the uniform-random reference policy ("random actions") is not.
pub const RANDOM_CAPTION: &str =
    "RANDOM (the paper's baseline) is fine-tuning from random initial weights, not the uniform random actions of the reference rows.";

fn seeds_phrase(rows: &[MethodRow]) -> String {
    match rows.first() {
        Some(r) if rows.iter().all(|x| x.n_seeds == r.n_seeds) => {
            format!("n = {} seed{} per method", r.n_seeds, if r.n_seeds == 1 { "" } else { "s" })
        }
        _ => format!(
            "seeds per method: {}",
            rows.iter().map(|r| format!("{} {}", r.method, r.n_seeds)).collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Render one table (heading, caption, table, IQM, Welch, references) as Markdown.
pub fn render_table(t: &TaskTable, spec: &TableSpec) -> Result<String> {
    let last = last_step(spec)?;
    let paper = if spec.with_paper { paper_table(t.task) } else { None };
    let mut s = String::new();
    match paper {
        Some(p) => writeln!(s, "## {}: fine-tuning on task {} (the paper's {})\n", p.label, t.task, p.paper_task),
        None => writeln!(s, "## Fine-tuning on task {}\n", t.task),
    }
    .ok();
    writeln!(
        s,
        "Team return after the given number of fine-tuning env steps: mean ± 95% confidence interval over \
         seeds (Student t, df = seeds - 1; {}), each seed's value being its mean over the evaluation episodes.",
        seeds_phrase(&t.rows)
    )
    .ok();
    if t.rows.iter().any(|r| r.method == "RANDOM") {
        // The paper's name for its baseline sits beside the uniform-random reference policy.
        writeln!(s, "{RANDOM_CAPTION}").ok();
    }
    if let Some((lo, hi)) = score_ends(&t.references) {
        writeln!(
            s,
            "In brackets, the normalized score (R - random) / (planner - random) of the mean: 0 is uniform random \
             actions ({lo:.2}), 1 the order-aware planner ({hi:.2}), both on the same evaluation episodes."
        )
        .ok();
    }
    if let Some(p) = paper {
        writeln!(
            s,
            "\"paper\" columns: Hu et al. 2023 {} (5 seeds; the paper calls its ± a 95% CI in the figures and a \
             standard deviation in Section 5.2).",
            p.label
        )
        .ok();
    }
    s.push('\n');
    // Header.
    let mut head = String::from("| Policy |");
    let mut rule = String::from("|---|");
    for &step in &spec.steps {
        write!(head, " {} steps |", thousands(step)).ok();
        rule.push_str("---:|");
        if paper.is_some() {
            head.push_str(" paper |");
            rule.push_str("---:|");
        }
    }
    writeln!(s, "{head}\n{rule}").ok();
    for r in &t.rows {
        write!(s, "| {} |", r.method).ok();
        for c in &r.cells {
            match c.normalized {
                Some(v) => write!(s, " {} ({v:.2}) |", fmt_summary(&c.summary)).ok(),
                None => write!(s, " {} |", fmt_summary(&c.summary)).ok(),
            };
            if paper.is_some() {
                match c.paper {
                    Some((m, h)) => write!(s, " {m:.2} ± {h:.2} |").ok(),
                    None => write!(s, " — |").ok(),
                };
            }
        }
        s.push('\n');
    }
    // IQM.
    let reps = t.rows.first().map_or(spec.bootstrap_reps, |r| r.iqm.reps);
    writeln!(
        s,
        "\nInterquartile mean at {} steps with a 95% stratified bootstrap interval (rliable's method: \
         scipy `trim_mean(x, 0.25)`; percentile interval of {} resamples of the seeds, bootstrap seed {}):\n",
        thousands(last),
        thousands(reps as u64),
        spec.bootstrap_seed
    )
    .ok();
    writeln!(s, "| Policy | IQM | 95% CI | seeds |\n|---|---:|---:|---:|").ok();
    for r in &t.rows {
        writeln!(s, "| {} | {:.2} | [{:.2}, {:.2}] | {} |", r.method, r.iqm.point, r.iqm.lo, r.iqm.hi, r.n_seeds).ok();
    }
    // Welch.
    match &t.comparison {
        Some(c) => match &c.result {
            Ok(w) => writeln!(
                s,
                "\nWelch's t-test, {} vs {} at {} steps (two-sided): t = {:.3}, df = {:.2}, p = {}.",
                c.a,
                c.b,
                thousands(c.step),
                w.t,
                w.df,
                fmt_p(w.p)
            ),
            Err(why) => writeln!(
                s,
                "\nWelch's t-test, {} vs {} at {} steps: not computed ({why}).",
                c.a,
                c.b,
                thousands(c.step)
            ),
        },
        None => writeln!(
            s,
            "\nWelch's t-test, {} vs {}: not computed (a method is missing from this table).",
            spec.compare.0, spec.compare.1
        ),
    }
    .ok();
    s.push('\n');
    s.push_str(&render_adaptation(&t.adaptation));
    if !t.references.is_empty() {
        s.push('\n');
        s.push_str(&render_reference_rows(&t.references));
    }
    Ok(s)
}

/// The whole `tables.md`: one table per task in input order, then (with more than one task) the
/// IQM of each method over all tasks, stratified by task.
pub fn render_tables(tasks: &[TaskRuns], spec: &TableSpec) -> Result<String> {
    let last = last_step(spec)?;
    let mut s = String::from("# Fine-tuning on the test tasks (Tables 1-2)\n\n");
    for t in tasks {
        s.push_str(&render_table(&compute_table(t, spec)?, spec)?);
        s.push('\n');
    }
    if tasks.len() > 1 {
        let mut names: Vec<&str> = Vec::new();
        for m in tasks.iter().flat_map(|t| &t.methods) {
            if !names.contains(&m.method.as_str()) {
                names.push(&m.method);
            }
        }
        let task_list = tasks.iter().map(|t| t.task.to_string()).collect::<Vec<_>>().join(", ");
        writeln!(
            s,
            "## All test tasks\n\nInterquartile mean at {} steps over all runs of tasks {task_list}, with a 95% \
             stratified bootstrap interval (seeds resampled within each task, {} resamples, bootstrap seed {}):\n",
            thousands(last),
            thousands(spec.bootstrap_reps as u64),
            spec.bootstrap_seed
        )
        .ok();
        writeln!(s, "| Policy | IQM | 95% CI | runs |\n|---|---:|---:|---:|").ok();
        for name in names {
            let strata = tasks
                .iter()
                .filter_map(|t| t.methods.iter().find(|m| m.method == name))
                .map(|m| values_at(m, last))
                .collect::<Result<Vec<_>>>()?;
            let runs: usize = strata.iter().map(Vec::len).sum();
            let mut rng = bootstrap_rng(spec.bootstrap_seed, &format!("all/{name}"));
            let ci = stats::stratified_bootstrap_iqm(&strata, spec.bootstrap_reps, &mut rng)?;
            writeln!(s, "| {name} | {:.2} | [{:.2}, {:.2}] | {runs} |", ci.point, ci.lo, ci.hi).ok();
        }
    }
    Ok(s)
}
