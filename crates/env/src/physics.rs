//! One physics step of the original OpenAI multiagent-particle-envs (`multiagent/core.py`):
//! action force, then pairwise soft contact forces, then semi-implicit integration
//! (`v = v (1 - damping) + F/m dt`, then `p = p + v dt` with the NEW velocity).
//!
//! The float operations are written in the reference's order (numpy evaluates left to right),
//! so chrono reproduces core.py's float64 trajectories to the last bit or nearly.
//!
//! Each stage is written once, over world-major arrays (agent `i` of world `e` at `i ne + e`):
//! the batched world calls it with its `ne` worlds, a single world with `ne = 1` (its arrays
//! are then the agent-major arrays of its [`WorldState`]). The loops run over rows of `ne`
//! floats ([`crate::state::row`]), which a batch's loops vectorize; a single world inlines them
//! with `ne = 1` and its team size as constants ([`crate::Env::step`] is compiled once per team
//! size), so the loops over worlds vanish and the loops over agents unroll without bounds checks.

use crate::params::{WorldParams, CONTACT_CUTOFF, MAX_AGENTS};
use crate::state::{row, row_mut, WorldState};

/// `log(1 + exp(z))` computed as numpy's `logaddexp(0, z)` does (npymath `npy_logaddexp`).
#[inline]
pub fn softplus(z: f64) -> f64 {
    if z == 0.0 {
        std::f64::consts::LN_2
    } else if z < 0.0 {
        z.exp().ln_1p()
    } else {
        z + (-z).exp().ln_1p()
    }
}

/// Action floats per agent: the x and y components of the force it pushes itself with, each
/// clipped to `[-1, 1]` and scaled by [`WorldParams::sensitivity`] ([`action_forces`]). A joint
/// action is `N * ACT_DIM` floats, agent by agent; every learner's actor outputs this many.
pub const ACT_DIM: usize = 2;

/// Forces (N) on every agent, accumulated in the reference's order.
#[derive(Debug, Clone, Copy)]
pub struct Forces {
    /// x components.
    pub fx: [f64; MAX_AGENTS],
    /// y components.
    pub fy: [f64; MAX_AGENTS],
}

/// Clip an action component to [-1, 1] (NaN becomes 0, so a broken policy cannot poison the state).
#[inline]
pub fn clip_action(a: f32) -> f64 {
    if a.is_nan() {
        0.0
    } else {
        (a as f64).clamp(-1.0, 1.0)
    }
}

/// Stage 1 over world-major arrays: agent `i`'s clipped action in world `e` (x at
/// `actions[(2 i) ne + e]`, y at `actions[(2 i + 1) ne + e]`, the layout of the batched world and,
/// with `ne = 1`, of a single one) times the sensitivity (`environment.py` `_set_action`) into
/// `fx`, `fy` (`i ne + e`). A single world also keeps the clipped actions ([`clip_action`]);
/// the batch does not store them, which at thousands of worlds is memory traffic it does not use.
#[inline(always)]
pub fn action_forces_worlds(p: &WorldParams, ne: usize, actions: &[f32], fx: &mut [f64], fy: &mut [f64]) {
    for i in 0..fx.len() / ne {
        let (ax, ay) = (row(actions, 2 * i, ne), row(actions, 2 * i + 1, ne));
        let (fx, fy) = (row_mut(fx, i, ne), row_mut(fy, i, ne));
        for e in 0..ne {
            fx[e] = clip_action(ax[e]) * p.sensitivity;
        }
        for e in 0..ne {
            fy[e] = clip_action(ay[e]) * p.sensitivity;
        }
    }
}

/// Stage 2 over world-major arrays: soft contact between every pair of agents of each world
/// (`World.get_collision_force`), pairs in the reference's order, `+` on a, `-` on b.
/// Coincident agents (`dist == 0`) exert no force (the reference would divide by zero). The
/// squared distances of a pair in every world first (one vectorized pass into `d2`, `ne`
/// floats of scratch), then the rare close pairs one by one.
#[inline(always)]
pub fn contact_forces_worlds(
    p: &WorldParams,
    n: usize,
    ne: usize,
    (px, py): (&[f64], &[f64]),
    (fx, fy): (&mut [f64], &mut [f64]),
    d2: &mut [f64],
) {
    let reach2 = contact_reach2(p);
    let d2 = &mut d2[..ne];
    for a in 0..n {
        for b in (a + 1)..n {
            let (xa, ya, xb, yb) = (row(px, a, ne), row(py, a, ne), row(px, b, ne), row(py, b, ne));
            for e in 0..ne {
                let dx = xa[e] - xb[e];
                let dy = ya[e] - yb[e];
                d2[e] = dx * dx + dy * dy;
            }
            for (e, &d2) in d2.iter().enumerate() {
                if d2 >= reach2 || d2 == 0.0 {
                    continue;
                }
                let (ia, ib) = (a * ne + e, b * ne + e);
                let dx = px[ia] - px[ib];
                let dy = py[ia] - py[ib];
                let (fx_ab, fy_ab) = pair_force(p, dx, dy, d2);
                fx[ia] += fx_ab;
                fy[ia] += fy_ab;
                fx[ib] -= fx_ab;
                fy[ib] -= fy_ab;
            }
        }
    }
}

/// Stage 3 over world-major arrays: damp, add the force, then move with the new velocity
/// (`World.integrate_state`), one flat pass over every agent of every world.
#[inline(always)]
pub fn integrate_worlds(
    p: &WorldParams,
    (px, py): (&mut [f64], &mut [f64]),
    (vx, vy): (&mut [f64], &mut [f64]),
    (fx, fy): (&[f64], &[f64]),
) {
    let keep = 1.0 - p.damping;
    let len = vx.len();
    let (vy, px, py, fx, fy) = (&mut vy[..len], &mut px[..len], &mut py[..len], &fx[..len], &fy[..len]);
    for k in 0..len {
        vx[k] = vx[k] * keep + fx[k] / p.mass * p.dt;
        vy[k] = vy[k] * keep + fy[k] / p.mass * p.dt;
        px[k] += vx[k] * p.dt;
        py[k] += vy[k] * p.dt;
    }
}

/// Stage 1 for one world: each agent's clipped action times the sensitivity. Writes the
/// clipped actions (agent-major x, y) into `clipped`. [`action_forces_worlds`] with one world.
#[inline]
pub fn action_forces(p: &WorldParams, n: usize, actions: &[f32], clipped: &mut [f64]) -> Forces {
    let mut f = Forces { fx: [0.0; MAX_AGENTS], fy: [0.0; MAX_AGENTS] };
    for (c, a) in clipped[..2 * n].iter_mut().zip(actions) {
        *c = clip_action(*a);
    }
    action_forces_worlds(p, 1, &actions[..2 * n], &mut f.fx[..n], &mut f.fy[..n]);
    f
}

/// Squared centre distance beyond which the contact force is skipped (see [`CONTACT_CUTOFF`]).
#[inline]
pub fn contact_reach2(p: &WorldParams) -> f64 {
    let reach = p.agent_radius + p.agent_radius + CONTACT_CUTOFF * p.contact_margin;
    reach * reach
}

/// The contact force on agent a from agent b (`-` of it acts on b), given `delta = p_a - p_b`
/// and its squared length `d2` (`0 < d2 < contact_reach2`): `contact_force * delta / dist *
/// k * softplus(-(dist - dist_min) / k)`, in core.py's operation order.
#[inline]
pub fn pair_force(p: &WorldParams, dx: f64, dy: f64, d2: f64) -> (f64, f64) {
    let dist_min = p.agent_radius + p.agent_radius;
    let k = p.contact_margin;
    let dist = d2.sqrt();
    let penetration = softplus(-(dist - dist_min) / k) * k;
    (p.contact_force * dx / dist * penetration, p.contact_force * dy / dist * penetration)
}

/// Stage 2 for one world ([`contact_forces_worlds`] with one world).
#[inline]
pub fn contact_forces(p: &WorldParams, s: &WorldState, f: &mut Forces) {
    let n = s.n;
    let mut d2 = [0.0];
    contact_forces_worlds(p, n, 1, (&s.px[..n], &s.py[..n]), (&mut f.fx[..n], &mut f.fy[..n]), &mut d2);
}

/// Stage 3 for one world ([`integrate_worlds`] with one world).
#[inline]
pub fn integrate(p: &WorldParams, s: &mut WorldState, f: &Forces) {
    let n = s.n;
    integrate_worlds(p, (&mut s.px[..n], &mut s.py[..n]), (&mut s.vx[..n], &mut s.vy[..n]), (&f.fx[..n], &f.fy[..n]));
}

/// One full physics step of one world; `clipped` receives the actions actually applied.
#[inline]
pub fn step(p: &WorldParams, s: &mut WorldState, actions: &[f32], clipped: &mut [f64]) {
    let mut f = action_forces(p, s.n, actions, clipped);
    contact_forces(p, s, &mut f);
    integrate(p, s, &f);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn softplus_matches_logaddexp() {
        // numpy: np.logaddexp(0, z) for these z (numpy 1.26, float64), printed with repr.
        assert_eq!(softplus(0.0), std::f64::consts::LN_2); // 0.6931471805599453
        assert_eq!(softplus(-1.0), 0.31326168751822286);
        assert_eq!(softplus(2.0), 2.1269280110429727);
        assert_eq!(softplus(-800.0), 0.0);
        assert_eq!(softplus(800.0), 800.0);
    }

    #[test]
    fn coincident_agents_feel_no_contact_force() {
        let p = WorldParams::default();
        let mut s = WorldState::zeros(2);
        let mut clipped = [0.0; 4];
        step(&p, &mut s, &[0.0; 4], &mut clipped);
        assert!(s.is_finite());
        assert_eq!(s.px[..2], [0.0, 0.0]);
    }

    #[test]
    fn contact_pushes_apart_symmetrically() {
        let p = WorldParams::default();
        let mut s = WorldState::zeros(2);
        s.px[0] = -0.1;
        s.px[1] = 0.1;
        let mut f = Forces { fx: [0.0; MAX_AGENTS], fy: [0.0; MAX_AGENTS] };
        contact_forces(&p, &s, &mut f);
        // delta = -0.2, dist = 0.2, penetration = 1e-3 * softplus(100) = 0.1 (+ 3.7e-47).
        assert!((f.fx[0] - (-100.0 * 0.1)).abs() < 1e-12, "{}", f.fx[0]);
        assert_eq!(f.fx[0], -f.fx[1]);
        assert_eq!(f.fy[0], 0.0);
    }

    #[test]
    fn actions_are_clipped() {
        let p = WorldParams::default();
        let mut c = [0.0; 4];
        let f = action_forces(&p, 2, &[3.0, -7.0, 0.5, f32::NAN], &mut c);
        assert_eq!(c, [1.0, -1.0, 0.5, 0.0]);
        assert_eq!(f.fx[0], 5.0);
        assert_eq!(f.fy[0], -5.0);
    }
}
