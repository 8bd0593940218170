//! Tasks: an order of the agents. Task `t` of the catalogue is the `t`-th permutation of `0..N`
//! in lexicographic order (paper 4.1: six tasks from the orders of three agents).

use crate::error::EnvError;
use crate::params::{MAX_AGENTS, MIN_AGENTS};

/// An order of the N agents: `order[k]` is the agent that must be k-th; its precedent is
/// `order[k - 1]`, and the first agent of the order has none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    n: usize,
    order: [u8; MAX_AGENTS],
    /// `precedent[i]` = the agent that must come before agent `i`, or `NO_PRECEDENT`.
    precedent: [u8; MAX_AGENTS],
}

const NO_PRECEDENT: u8 = u8::MAX;

/// Number of tasks (orders) for `n` agents: `n!`.
pub fn task_count(n: usize) -> usize {
    (1..=n).product()
}

/// Check a team size against the allowed range.
pub fn check_agents(name: &str, n: usize) -> Result<(), EnvError> {
    if (MIN_AGENTS..=MAX_AGENTS).contains(&n) {
        Ok(())
    } else {
        Err(EnvError::range(name, n, format!("must be between {MIN_AGENTS} and {MAX_AGENTS}")))
    }
}

impl Task {
    /// A task from an explicit order; fails unless `order` is a permutation of `0..order.len()`.
    pub fn from_order(order: &[usize]) -> Result<Self, EnvError> {
        let n = order.len();
        check_agents("number of agents in the order", n)?;
        let mut seen = [false; MAX_AGENTS];
        for &a in order {
            if a >= n || seen[a] {
                return Err(EnvError::NotAPermutation { order: order.to_vec(), n });
            }
            seen[a] = true;
        }
        let mut t = Task { n, order: [0; MAX_AGENTS], precedent: [NO_PRECEDENT; MAX_AGENTS] };
        for (k, &a) in order.iter().enumerate() {
            t.order[k] = a as u8;
            if k > 0 {
                t.precedent[a] = order[k - 1] as u8;
            }
        }
        Ok(t)
    }

    /// Task `index` of the lexicographic catalogue of `n` agents (`name` is used in the error).
    pub fn from_index(n: usize, index: usize) -> Result<Self, EnvError> {
        check_agents("agents", n)?;
        let count = task_count(n);
        if index >= count {
            return Err(EnvError::range(
                "task",
                index,
                format!("must be between 0 and {} ({n} agents have {count} orders)", count - 1),
            ));
        }
        // Factorial number system: the leading digit picks among the remaining agents.
        let mut rest: Vec<usize> = (0..n).collect();
        let mut order = Vec::with_capacity(n);
        let mut idx = index;
        for k in (0..n).rev() {
            let f = task_count(k);
            order.push(rest.remove(idx / f));
            idx %= f;
        }
        Self::from_order(&order)
    }

    /// Number of agents.
    pub fn n_agents(&self) -> usize {
        self.n
    }

    /// The order: `order()[k]` is the k-th agent.
    pub fn order(&self) -> Vec<usize> {
        self.order[..self.n].iter().map(|&a| a as usize).collect()
    }

    /// The agent that must precede `agent`, or `None` for the first of the order.
    #[inline]
    pub fn precedent(&self, agent: usize) -> Option<usize> {
        match self.precedent[agent] {
            NO_PRECEDENT => None,
            p => Some(p as usize),
        }
    }

    /// Place of `agent` in the order (0 = first).
    pub fn rank(&self, agent: usize) -> usize {
        self.order[..self.n].iter().position(|&a| a as usize == agent).expect("agent in order")
    }
}

/// Which catalogue tasks are for (pre-)training and which are held out for testing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Split {
    /// Training task indices.
    pub train: Vec<usize>,
    /// Test task indices.
    pub test: Vec<usize>,
}

impl Split {
    /// The paper's split for 3 agents (section 4.1, "four of them as training tasks"): train 0-3,
    /// test 4 and 5. For other team sizes: the last `max(1, n!/3)` orders are held out.
    pub fn default_for(n: usize) -> Self {
        let count = task_count(n);
        let n_test = if n == 3 { 2 } else { (count / 3).max(1) };
        Split { train: (0..count - n_test).collect(), test: (count - n_test..count).collect() }
    }

    /// Check indices against the catalogue: non-empty, in range, no duplicate, no overlap.
    pub fn validate(&self, n: usize) -> Result<(), EnvError> {
        let count = task_count(n);
        for (name, list) in [("split.train", &self.train), ("split.test", &self.test)] {
            if list.is_empty() {
                return Err(EnvError::range(name, "[]", "must name at least one task"));
            }
            for (k, &t) in list.iter().enumerate() {
                if t >= count {
                    return Err(EnvError::range(
                        name,
                        t,
                        format!("must be between 0 and {} ({n} agents have {count} orders)", count - 1),
                    ));
                }
                if list[..k].contains(&t) {
                    return Err(EnvError::range(name, t, "is listed twice"));
                }
            }
        }
        if let Some(t) = self.train.iter().find(|t| self.test.contains(t)) {
            return Err(EnvError::range("split.test", t, "is also a training task"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_of_three_is_lexicographic() {
        let want = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
        for (t, w) in want.iter().enumerate() {
            assert_eq!(Task::from_index(3, t).unwrap().order(), w.to_vec(), "task {t}");
        }
        assert!(Task::from_index(3, 6).is_err());
    }

    #[test]
    fn catalogue_is_all_permutations_in_order() {
        for n in 2..=5 {
            let orders: Vec<_> = (0..task_count(n)).map(|t| Task::from_index(n, t).unwrap().order()).collect();
            for w in orders.windows(2) {
                assert!(w[0] < w[1], "n={n}: {:?} !< {:?}", w[0], w[1]);
            }
        }
    }

    #[test]
    fn precedents_follow_the_order() {
        let t = Task::from_index(3, 4).unwrap(); // (2, 0, 1)
        assert_eq!(t.precedent(2), None);
        assert_eq!(t.precedent(0), Some(2));
        assert_eq!(t.precedent(1), Some(0));
        assert_eq!(t.rank(1), 2);
    }

    #[test]
    fn bad_orders_are_rejected() {
        assert!(Task::from_order(&[0, 0, 1]).is_err());
        assert!(Task::from_order(&[0, 3, 1]).is_err());
        assert!(Task::from_order(&[0]).is_err());
        let e = Task::from_index(3, 6).unwrap_err().to_string();
        assert_eq!(e, "task = 6: must be between 0 and 5 (3 agents have 6 orders)");
    }

    #[test]
    fn split_validation() {
        assert_eq!(Split::default_for(3), Split { train: vec![0, 1, 2, 3], test: vec![4, 5] });
        Split::default_for(3).validate(3).unwrap();
        Split::default_for(4).validate(4).unwrap();
        assert!(Split { train: vec![0, 1], test: vec![1] }.validate(3).is_err());
        assert!(Split { train: vec![], test: vec![1] }.validate(3).is_err());
        assert!(Split { train: vec![0, 6], test: vec![1] }.validate(3).is_err());
        assert!(Split { train: vec![0, 0], test: vec![1] }.validate(3).is_err());
    }
}
