//! chrono-env: the particle world of the paper (original MPE `core.py` physics), its
//! chronological tasks and reward, policies that need no learning, and the rollout loops (one world, many worlds).
//!
//! No ML, no I/O. Every random draw comes from an RNG passed in by the caller.
pub mod batch;
pub mod batch_rollout;
pub mod context;
pub mod env;
pub mod error;
pub mod order_context;
pub mod params;
pub mod physics;
pub mod planner;
pub mod policy;
pub mod rollout;
pub mod saved;
pub mod scenario;
pub mod scripted;
pub mod state;
pub mod task;
pub mod world_spec;

pub use batch::BatchEnv;
pub use batch_rollout::{BatchObserver, BatchPolicy, BatchRollout, BatchStats, BatchStep, PerWorld};
pub use context::OrderBelief;
pub use env::{Env, EnvConfig};
pub use error::EnvError;
pub use order_context::{OrderContext, CONTEXT_FEATURES};
pub use params::{WorldParams, MAX_AGENTS, MIN_AGENTS};
pub use physics::ACT_DIM;
pub use planner::{Planner, PlannerConfig};
pub use policy::{Policy, RandomPolicy, ZeroPolicy};
pub use rollout::{EpisodeStats, Flow, Observer, Rollout, Transition};
pub use scenario::{obs_dim, ScenarioParams};
pub use scripted::ScriptedPolicy;
pub use state::WorldState;
pub use task::{task_count, Split, Task};
pub use world_spec::WorldSpec;
