//! [`WorldSpec`]: a world as a user states it, and the one path from that to a world's config
//! and task for every front end: a config file's `[env]` and `tasks.task` (chrono-run), a
//! command's flags (the CLI) and a Python call's arguments (chrono_marl).

use crate::env::EnvConfig;
use crate::error::EnvError;
use crate::scenario::ScenarioParams;
use crate::task::Task;

/// The scenario's parameters and a task index, as read from the user: unchecked.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WorldSpec {
    /// Team size, beta, landmark separation, episode length, observation options.
    pub scenario: ScenarioParams,
    /// Index of the order in the catalogue of `scenario.n_agents` agents.
    pub task: usize,
}

impl WorldSpec {
    /// Check every value, in one order (the team size, the scenario's other parameters, then the
    /// task), and give the world's config and task. An error names the value at fault by its key
    /// here (`agents`, `beta`, `min-landmark-separation`, `episode-len`, `task`); a front end
    /// spells it its own way (`env.agents`, `--agents`, `n_agents`) with [`EnvError::renamed`].
    pub fn resolve(&self) -> Result<(EnvConfig, Task), EnvError> {
        self.scenario.validate()?;
        let task = Task::from_index(self.scenario.n_agents, self.task)?;
        Ok((EnvConfig { scenario: self.scenario, ..Default::default() }, task))
    }
}

impl EnvError {
    /// The same error with the key at fault spelled by `name` (a front end's own spelling of
    /// [`WorldSpec::resolve`]'s keys); an error without a key is returned as it is.
    pub fn renamed(self, name: impl FnOnce(&str) -> String) -> EnvError {
        match self {
            EnvError::OutOfRange { name: key, value, allowed } => {
                EnvError::OutOfRange { name: name(&key), value, allowed }
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(n_agents: usize, beta: f64, task: usize) -> WorldSpec {
        WorldSpec { scenario: ScenarioParams { n_agents, beta, ..Default::default() }, task }
    }

    #[test]
    fn a_good_spec_gives_its_world_and_task() {
        let (cfg, task) = spec(4, 3.0, 23).resolve().unwrap();
        assert_eq!((cfg.scenario.n_agents, cfg.scenario.beta), (4, 3.0));
        assert_eq!(task, Task::from_index(4, 23).unwrap());
        assert!(cfg.init(task).is_ok());
    }

    #[test]
    fn each_bad_value_is_named_by_its_key_in_one_order() {
        for (s, key) in [
            (spec(9, -1.0, 99), "agents"),
            (spec(3, -1.0, 99), "beta"),
            (spec(3, 1.0, 6), "task"),
            (spec(2, 1.0, 2), "task"),
        ] {
            match s.resolve().unwrap_err() {
                EnvError::OutOfRange { name, .. } => assert_eq!(name, key, "{s:?}"),
                e => panic!("{e}"),
            }
        }
        let e = spec(3, f64::NAN, 0).resolve().unwrap_err().renamed(|k| format!("env.{k}"));
        assert!(e.to_string().starts_with("env.beta = NaN: "), "{e}");
    }
}
