//! The state of one world: positions and velocities of the agents, positions of the landmarks,
//! as a small struct of fixed-size arrays (no heap, `Copy`).

use crate::params::MAX_AGENTS;

/// Row `i` of a world-major array of `ne` worlds (agent, landmark or feature `i` of every world:
/// `a[i ne..(i + 1) ne]`), exactly `ne` long, so that a loop over `0..ne` indexes it without
/// bounds checks and, with `ne = 1`, is one element: the stages of the step are written over
/// these rows, for the batched and the single world alike.
#[inline(always)]
pub fn row<T>(a: &[T], i: usize, ne: usize) -> &[T] {
    &a[i * ne..][..ne]
}

/// [`row`], mutable.
#[inline(always)]
pub fn row_mut<T>(a: &mut [T], i: usize, ne: usize) -> &mut [T] {
    &mut a[i * ne..][..ne]
}

/// Positions (m) and velocities (m/s) of up to `MAX_AGENTS` agents and landmarks.
/// Only the first `n` entries of each array are meaningful.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldState {
    /// Number of agents (and landmarks).
    pub n: usize,
    /// Agent x positions.
    pub px: [f64; MAX_AGENTS],
    /// Agent y positions.
    pub py: [f64; MAX_AGENTS],
    /// Agent x velocities.
    pub vx: [f64; MAX_AGENTS],
    /// Agent y velocities.
    pub vy: [f64; MAX_AGENTS],
    /// Landmark x positions.
    pub lx: [f64; MAX_AGENTS],
    /// Landmark y positions.
    pub ly: [f64; MAX_AGENTS],
}

impl WorldState {
    /// All agents and landmarks at the origin, at rest.
    pub fn zeros(n: usize) -> Self {
        let z = [0.0; MAX_AGENTS];
        WorldState { n, px: z, py: z, vx: z, vy: z, lx: z, ly: z }
    }

    /// Distance from agent `i` to its landmark (landmark `i`).
    #[inline]
    pub fn dist_to_landmark(&self, i: usize) -> f64 {
        let dx = self.px[i] - self.lx[i];
        let dy = self.py[i] - self.ly[i];
        (dx * dx + dy * dy).sqrt()
    }

    /// Distance between agents `i` and `j`.
    #[inline]
    pub fn dist_agents(&self, i: usize, j: usize) -> f64 {
        let dx = self.px[i] - self.px[j];
        let dy = self.py[i] - self.py[j];
        (dx * dx + dy * dy).sqrt()
    }

    /// True when every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        let n = self.n;
        [&self.px, &self.py, &self.vx, &self.vy, &self.lx, &self.ly]
            .iter()
            .all(|a| a[..n].iter().all(|v| v.is_finite()))
    }
}
