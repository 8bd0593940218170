//! The table of an ablation over seeds: for each setting (a folder whose subfolders are one run
//! each, `chrono train --out SETTING/s<seed>`; runs without a checkpoint, unfinished, are left
//! out), the evaluation return of every seed's last row
//! of `train.csv`, summarized as the median with a distribution-free 95% interval (order
//! statistics), the mean with its Student-t 95% interval, the interquartile mean with rliable's
//! bootstrap interval, and Welch's p against the first setting. `--at=I` takes the row of
//! iteration `I` instead of the last; `--curve=I,J,...` prints instead each setting's median
//! at those iterations.
//!
//! ```sh
//! cargo run --release -p chrono-mappo --example ablation_table -- [--at=I | --curve=I,J,...] NAME=DIR [NAME=DIR ...]
//! ```

use std::path::Path;

use chrono_stats::{stratified_bootstrap_iqm, summarize, welch_t_test, Quantile};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The `mean_return` of `dir/train.csv`'s row at iteration `at` (the last row if `None`), with
/// the row's iteration.
fn row_return(dir: &Path, at: Option<u64>) -> Result<(u64, f64), String> {
    let path = dir.join("train.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = header.iter().position(|c| *c == "mean_return").ok_or(format!("{}: no mean_return", path.display()))?;
    let row = match at {
        None => lines.last(),
        Some(i) => lines.find(|l| l.split(',').next() == Some(i.to_string().as_str())),
    };
    let f: Vec<&str> = row.ok_or(format!("{}: no row at {at:?}", path.display()))?.split(',').collect();
    let it = f[0].parse().map_err(|e| format!("{}: {e}", path.display()))?;
    let r = f[col].parse().map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((it, r))
}

/// The `k`-th and `n + 1 - k`-th order statistics bracket the median with probability
/// `1 - 2 P(Binomial(n, 1/2) < k)`; the largest `k` whose coverage is at least 95%.
fn median_interval(sorted: &[f64]) -> Option<(f64, f64, f64)> {
    let n = sorted.len();
    let pmf = |j: usize| (0..j).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64) / 2f64.powi(n as i32);
    let mut best = None;
    let mut below = 0.0;
    for k in 1..=n / 2 {
        below += pmf(k - 1);
        let cover = 1.0 - 2.0 * below;
        if cover < 0.95 {
            break;
        }
        best = Some((sorted[k - 1], sorted[n - k], cover));
    }
    best
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    }
}

fn main() -> Result<(), String> {
    let mut groups: Vec<(String, Vec<f64>, u64)> = Vec::new();
    let mut curves: Vec<(String, usize, Vec<f64>)> = Vec::new();
    let mut at = None;
    let mut curve: Option<Vec<u64>> = None;
    for arg in std::env::args().skip(1) {
        if let Some(list) = arg.strip_prefix("--curve=") {
            let its = list.split(',').map(|i| i.parse::<u64>().map_err(|e| format!("{arg}: {e}")));
            curve = Some(its.collect::<Result<_, _>>()?);
            continue;
        }
        if let Some(i) = arg.strip_prefix("--at=") {
            at = Some(i.parse::<u64>().map_err(|e| format!("{arg}: {e}"))?);
            continue;
        }
        let (name, dir) = arg.split_once('=').ok_or(format!("{arg}: expected NAME=DIR"))?;
        let mut runs: Vec<_> = std::fs::read_dir(dir)
            .map_err(|e| format!("{dir}: {e}"))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            // A finished run has its checkpoint; a running one only part of its curve.
            .filter(|p| p.join("checkpoint.safetensors").is_file())
            .collect();
        runs.sort();
        if let Some(its) = &curve {
            curves.push((
                name.to_string(),
                runs.len(),
                its.iter()
                    .map(|&i| {
                        let mut v = runs
                            .iter()
                            .map(|r| row_return(r, Some(i)).map(|(_, x)| x))
                            .collect::<Result<Vec<_>, _>>()?;
                        v.sort_by(f64::total_cmp);
                        Ok(median(&v))
                    })
                    .collect::<Result<Vec<f64>, String>>()?,
            ));
            continue;
        }
        let mut xs = Vec::new();
        let mut iters = 0;
        for r in &runs {
            let (it, x) = row_return(r, at)?;
            iters = it;
            xs.push(x);
        }
        if xs.len() < 2 {
            return Err(format!("{dir}: {} finished runs, need 2", xs.len()));
        }
        groups.push((name.to_string(), xs, iters));
    }
    if let Some(its) = &curve {
        let head: Vec<String> = its.iter().map(|i| i.to_string()).collect();
        println!("| setting (seeds) | {} |", head.join(" | "));
        println!("|---|{}", "---:|".repeat(its.len()));
        for (name, n, meds) in &curves {
            let cells: Vec<String> = meds.iter().map(|m| format!("{m:.2}")).collect();
            println!("| {name} ({n}) | {} |", cells.join(" | "));
        }
        return Ok(());
    }
    println!(
        "| setting | seeds | iterations | median [95% interval] | mean ± 95% | IQM [95% bootstrap] | Welch p vs {} |",
        groups.first().map_or("", |g| g.0.as_str())
    );
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (name, xs, iters) in &groups {
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        let med = median(&sorted);
        let interval = median_interval(&sorted)
            .map_or("n/a".to_string(), |(lo, hi, c)| format!("[{lo:.2}, {hi:.2}] ({:.1}%)", 100.0 * c));
        let s = summarize(xs, Quantile::Exact).map_err(|e| e.to_string())?;
        let iqm = stratified_bootstrap_iqm(std::slice::from_ref(xs), 50_000, &mut ChaCha8Rng::seed_from_u64(0))
            .map_err(|e| e.to_string())?;
        let p = if std::ptr::eq(xs, &groups[0].1) {
            "".to_string()
        } else {
            welch_t_test(xs, &groups[0].1).map_or_else(|e| e.to_string(), |w| format!("{:.3}", w.p))
        };
        println!(
            "| {name} | {} | {iters} | {med:.2} {interval} | {:.2} ± {:.2} | {:.2} [{:.2}, {:.2}] | {p} |",
            xs.len(),
            s.mean,
            s.ci95,
            iqm.point,
            iqm.lo,
            iqm.hi
        );
    }
    Ok(())
}
