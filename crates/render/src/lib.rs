//! chrono-render: draws one episode of the chronological particle world.
//!
//! The 2x2 arena, the landmarks coloured like their agent (as in the paper's Figure 1) and
//! numbered like it, 0 to N-1 (the numbers of the order in a title, [`order_text`], and of
//! `chrono tasks`), a legend with the order in those numbers from first to last, the agents as
//! discs of their radius (0.15 m) with their trails, a red outline on agents that overlap
//! another, a dashed ring on agents that are closer to their landmark than their precedent is to
//! its own (the order penalty is active), and the step and the running team return.
//!
//! Record an [`Episode`] with the [`Recorder`] observer of the one rollout loop (or
//! [`Episode::record`]), then [`render_svg`] (an animated SVG, SMIL, self-contained; its still
//! shows the last frame) or [`render_gif`] / [`encode_gif`]. Both draw the same scene and are
//! deterministic: the same episode and style give the same bytes.
//!
//! ```
//! use chrono_env::{EnvConfig, ScriptedPolicy, Task};
//! use rand::SeedableRng;
//! use rand_chacha::ChaCha8Rng;
//!
//! let task = Task::from_index(3, 2).unwrap();
//! let mut env = EnvConfig::default().init(task).unwrap();
//! let mut policy = ScriptedPolicy::new(task, 1.0);
//! let (mut env_rng, mut policy_rng) = (ChaCha8Rng::seed_from_u64(0), ChaCha8Rng::seed_from_u64(1));
//! let ep = chrono_render::Episode::record(&mut env, &mut policy, &mut env_rng, &mut policy_rng).unwrap();
//! assert_eq!(ep.frames.len(), 26);
//! let svg = chrono_render::render_svg(&ep, &chrono_render::Style::default());
//! assert!(svg.contains("<animate"));
//! ```
pub mod episode;
pub mod error;
pub mod raster;
mod scene;
pub mod style;
pub mod svg;

pub use episode::{order_text, Episode, Frame, Recorder};
pub use error::RenderError;
pub use raster::{encode_gif, render_frames_rgb, render_gif, render_last_frame_rgb};
pub use style::{Rgb, Style, PALETTE};
pub use svg::render_svg;

/// Episodes for the unit tests: a recorded scripted one and hand-made states.
#[cfg(test)]
pub(crate) mod testutil {
    use chrono_env::{EnvConfig, ScenarioParams, ScriptedPolicy, Task, WorldState};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::{Episode, Frame};

    /// The scripted policy's episode of `task` for `n` agents, seed `seed`.
    pub fn scripted(n: usize, task: usize, seed: u64) -> Episode {
        let task = Task::from_index(n, task).unwrap();
        let cfg = EnvConfig { scenario: ScenarioParams { n_agents: n, ..Default::default() }, ..Default::default() };
        let mut env = cfg.init(task).unwrap();
        let mut policy = ScriptedPolicy::new(task, 1.0);
        let (mut e, mut p) = (ChaCha8Rng::seed_from_u64(seed), ChaCha8Rng::seed_from_u64(seed + 1000));
        Episode::record(&mut env, &mut policy, &mut e, &mut p).unwrap()
    }

    /// Three agents at `agents`, landmarks far apart on the bottom row, order 0, 1, 2.
    pub fn state(agents: [(f64, f64); 3]) -> WorldState {
        let mut s = WorldState::zeros(3);
        for (i, (x, y)) in agents.into_iter().enumerate() {
            (s.px[i], s.py[i]) = (x, y);
            (s.lx[i], s.ly[i]) = (-0.8 + 0.8 * i as f64, -0.8);
        }
        s
    }

    /// A one-frame episode of `state` with order 0, 1, 2.
    pub fn still(state: WorldState) -> Episode {
        Episode::new(Task::from_order(&[0, 1, 2]).unwrap(), vec![Frame::initial(state)])
    }
}
