//! Which learner wrote a checkpoint: its safetensors header's `format` metadata
//! (`chrono-maddpg/1 ...` or `chrono-mappo/1 ...`), read before the file is loaded, so that
//! one learner's checkpoint handed to the other is refused with a message naming both instead
//! of a missing tensor.
use std::path::Path;

use crate::config::LearnerKind;
use crate::error::{Error, Result};

/// The learner whose `format` the checkpoint at `path` carries; `None` when the file cannot be
/// read or is not a chrono checkpoint (the learner's own loader then says why).
pub fn learner_of(path: &Path) -> Option<LearnerKind> {
    let bytes = std::fs::read(path).ok()?;
    let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).ok()?;
    let format = meta.metadata().as_ref()?.get("format")?.clone();
    match format.split_whitespace().next()? {
        chrono_maddpg::checkpoint::FORMAT => Some(LearnerKind::Maddpg),
        chrono_mappo::state::FORMAT => Some(LearnerKind::Mappo),
        _ => None,
    }
}

/// A usage error when the checkpoint `flag` names was written by the other learner than
/// `learner`, the run's.
pub fn check_learner(flag: &str, path: &Path, learner: LearnerKind) -> Result<()> {
    match learner_of(path) {
        Some(found) if found != learner => Err(Error::Usage(format!(
            "{flag} {}: a {} checkpoint, and this run's learner is {} (run.learner = \"{}\"): pass a {} checkpoint, or a config with run.learner = \"{}\"",
            path.display(),
            found.name().to_uppercase(),
            learner.name().to_uppercase(),
            learner.name(),
            learner.name().to_uppercase(),
            found.name()
        ))),
        _ => Ok(()),
    }
}
