//! The one error type of the core: every rejected input names the argument and the rule it broke.

use thiserror::Error;

/// Errors raised by the core. Each message names the argument and the violated rule, so the
/// bindings can forward it verbatim (`InvalidParameter`/`InvalidInput` → `ValueError`).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A model or controller parameter breaks a condition of Theorem 5 (SPEC §1) or is not finite.
    #[error("invalid parameter {name}: {rule}")]
    InvalidParameter {
        /// Argument name as the user wrote it (`b`, `alpha`, `beta`, `d`, `inertia`, ...).
        name: &'static str,
        /// The rule, with the offending values.
        rule: String,
    },
    /// A simulation input (initial state, horizon, tolerance, sample times) is unusable.
    #[error("invalid input {name}: {rule}")]
    InvalidInput {
        /// Argument name (`x0`, `t_end`, `settle_tol`, `times`, ...).
        name: &'static str,
        /// The rule, with the offending values.
        rule: String,
    },
    /// A request whose size comes from a run-time name (a Python keyword, a command-line
    /// option) and breaks a rule, e.g. the memory budget of [`crate::memory`].
    #[error("invalid input {name}: {rule}")]
    Request {
        /// Argument name (`n`, `x1, x2`, `max_events`, `--n`, ...).
        name: String,
        /// The rule, with the offending values.
        rule: String,
    },
}

impl CoreError {
    pub(crate) fn param(name: &'static str, rule: impl Into<String>) -> Self {
        Self::InvalidParameter {
            name,
            rule: rule.into(),
        }
    }

    pub(crate) fn over_budget_input(name: &str, rule: impl Into<String>) -> Self {
        Self::Request {
            name: name.to_owned(),
            rule: rule.into(),
        }
    }

    pub(crate) fn input(name: &'static str, rule: impl Into<String>) -> Self {
        Self::InvalidInput {
            name,
            rule: rule.into(),
        }
    }
}

/// Rejects NaN and infinities in a parameter, naming it.
pub(crate) fn finite_param(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CoreError::param(
            name,
            format!("must be finite, got {value}"),
        ))
    }
}

/// Rejects NaN and infinities in a simulation input, naming it.
pub(crate) fn finite_input(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CoreError::input(
            name,
            format!("must be finite, got {value}"),
        ))
    }
}
