//! What the agents' observations say about the order: none (the paper's observation), the
//! precedent inferred from the rewards (crate::context holds the inference), or the true one.
//! A small config type of its own, so the scenario, the env, the scripted controller and the
//! planner can name it without depending on the inference, and configs can hold it typed
//! (`context = "inferred"` in TOML).

use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// Extra observation floats per agent when a context is on: the wait distance `h_i` (m) and
/// 1.0 when the precedent is known (one candidate left), else 0.0.
pub const CONTEXT_FEATURES: usize = 2;

/// What the agents' observations say about the order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OrderContext {
    /// Nothing: the paper's observation (5n + 2 floats).
    #[default]
    None,
    /// The precedent inferred from the episode's rewards so far ([`crate::OrderBelief`]).
    Inferred,
    /// The true precedent (an upper bound for inference, not a fair comparison).
    Oracle,
}

impl OrderContext {
    /// Every accepted name, as in configs.
    pub const NAMES: [&'static str; 3] = ["none", "inferred", "oracle"];

    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            OrderContext::None => "none",
            OrderContext::Inferred => "inferred",
            OrderContext::Oracle => "oracle",
        }
    }

    /// Parse a config name; the error names `env.context`.
    pub fn parse(s: &str) -> Result<Self, EnvError> {
        match s {
            "none" => Ok(OrderContext::None),
            "inferred" => Ok(OrderContext::Inferred),
            "oracle" => Ok(OrderContext::Oracle),
            _ => Err(EnvError::range("context", format!("{s:?}"), "must be one of none, inferred, oracle")),
        }
    }

    /// Floats this context adds to each agent's observation.
    pub const fn features(self) -> usize {
        match self {
            OrderContext::None => 0,
            _ => CONTEXT_FEATURES,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_serde_agree() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Holder {
            context: OrderContext,
        }
        for name in OrderContext::NAMES {
            let c = OrderContext::parse(name).unwrap();
            assert_eq!(c.name(), name);
            let text = format!("context = \"{name}\"\n");
            assert_eq!(toml::from_str::<Holder>(&text).unwrap(), Holder { context: c });
            assert_eq!(toml::to_string(&Holder { context: c }).unwrap(), text);
        }
        assert!(toml::from_str::<Holder>("context = \"Inferred\"").is_err());
        let e = OrderContext::parse("both").unwrap_err().to_string();
        assert!(e.contains("context") && e.contains("none, inferred, oracle"), "{e}");
        assert_eq!(OrderContext::default(), OrderContext::None);
        assert_eq!((OrderContext::None.features(), OrderContext::Oracle.features()), (0, CONTEXT_FEATURES));
    }
}
