//! chrono-env: the particle world of the paper, its chronological tasks, and the one rollout loop.
pub mod policy;

pub use policy::Policy;
