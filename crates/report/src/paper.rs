//! The paper's Tables 1-2 as published (Hu et al. 2023, Section 5.2), transcribed, and the
//! fine-tuning steps of their columns: what our tables put beside our numbers.

/// The fine-tuning steps of the paper's table columns (env steps; 25 per episode, so episodes 0,
/// 80, 160, 240, 400).
pub const PAPER_STEPS: [u64; 5] = [0, 2_000, 4_000, 6_000, 10_000];

/// One of the paper's tables, transcribed from Hu et al. 2023 (Applied Sciences 13, 9174).
#[derive(Debug, Clone, Copy)]
pub struct PaperTable {
    /// Our task number (4 or 5: the two test tasks).
    pub task: usize,
    /// "Table 1" / "Table 2".
    pub label: &'static str,
    /// What the paper calls the task.
    pub paper_task: &'static str,
    /// (method, [(mean, ±) at PAPER_STEPS]).
    pub rows: [(&'static str, [(f64, f64); 5]); 3],
}

/// The paper's Tables 1 and 2. The paper says "95% CI" in its figure captions but "average
/// rewards and standard deviations" in the text of Section 5.2; which one its ± is, is not stated.
pub const PAPER_TABLES: [PaperTable; 2] = [
    PaperTable {
        task: 4,
        label: "Table 1",
        paper_task: "task 1",
        rows: [
            ("META", [(-44.21, 2.86), (-49.26, 3.66), (-45.79, 1.20), (-43.13, 2.51), (-37.32, 1.85)]),
            ("DR", [(-45.01, 2.08), (-53.17, 2.76), (-52.08, 2.33), (-52.15, 3.10), (-52.22, 4.12)]),
            ("RANDOM", [(-121.32, 3.54), (-70.35, 3.24), (-58.12, 3.24), (-52.13, 1.78), (-43.32, 2.66)]),
        ],
    },
    PaperTable {
        task: 5,
        label: "Table 2",
        paper_task: "task 2",
        rows: [
            ("META", [(-43.78, 2.81), (-47.44, 3.42), (-47.10, 2.73), (-43.62, 2.59), (-38.18, 2.05)]),
            ("DR", [(-46.04, 4.04), (-55.44, 2.47), (-53.09, 2.32), (-52.09, 2.74), (-50.28, 2.88)]),
            ("RANDOM", [(-122.00, 6.68), (-75.98, 2.98), (-59.56, 3.19), (-52.83, 2.03), (-44.38, 3.48)]),
        ],
    },
];

/// The paper's table for one of our tasks, if it has one.
pub fn paper_table(task: usize) -> Option<&'static PaperTable> {
    PAPER_TABLES.iter().find(|t| t.task == task)
}

/// The paper's `(mean, ±)` for a method at a step on a task, if the paper reports it.
pub fn paper_cell(task: usize, method: &str, step: u64) -> Option<(f64, f64)> {
    let col = PAPER_STEPS.iter().position(|&s| s == step)?;
    let (_, cells) = paper_table(task)?.rows.iter().find(|(m, _)| m.eq_ignore_ascii_case(method))?;
    Some(cells[col])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_cells() {
        assert_eq!(paper_cell(4, "META", 0), Some((-44.21, 2.86)));
        assert_eq!(paper_cell(4, "META", 10_000), Some((-37.32, 1.85)));
        assert_eq!(paper_cell(4, "DR", 10_000), Some((-52.22, 4.12)));
        assert_eq!(paper_cell(4, "RANDOM", 0), Some((-121.32, 3.54)));
        assert_eq!(paper_cell(5, "META", 0), Some((-43.78, 2.81)));
        assert_eq!(paper_cell(5, "RANDOM", 10_000), Some((-44.38, 3.48)));
        assert_eq!(paper_cell(5, "DR", 10_000), Some((-50.28, 2.88)));
        assert_eq!(paper_cell(5, "META", 125), None);
        assert_eq!(paper_cell(1, "META", 0), None);
    }
}
