//! The one error type of the core: every rejected input names the argument and the rule it broke.

use thiserror::Error;

/// Errors raised by the core. Each message names the argument and the violated rule, so the
/// bindings can forward it with its fields (the Python binding raises one exception class per
/// variant, each a `ValueError`).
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
    /// An input named at run time (a Python keyword, a command-line option, an environment
    /// variable) that breaks a rule, e.g. a memory size that does not parse.
    #[error("invalid input {name}: {rule}")]
    Request {
        /// Argument name (`memory_budget`, `CRUISE_SMC_MEMORY_BUDGET`, `--n`, ...).
        name: String,
        /// The rule, with the offending values.
        rule: String,
    },
    /// A request whose worst-case memory is above the budget of [`crate::memory`]; refused
    /// before anything is allocated.
    #[error("invalid input {name}: {rule}")]
    MemoryBudget {
        /// The argument that sets the size (`n`, `x1, x2`, `max_events`, `samples`, ...).
        name: String,
        /// The rule, with the bytes needed, how they are counted and the budget.
        rule: String,
        /// Bytes the request needs.
        needed: u128,
        /// Bytes of the budget.
        budget: u64,
    },
}

impl CoreError {
    pub(crate) fn param(name: &'static str, rule: impl Into<String>) -> Self {
        Self::InvalidParameter {
            name,
            rule: rule.into(),
        }
    }

    pub(crate) fn request(name: &str, rule: impl Into<String>) -> Self {
        Self::Request {
            name: name.to_owned(),
            rule: rule.into(),
        }
    }

    pub(crate) fn over_budget(
        name: &str,
        rule: impl Into<String>,
        needed: u128,
        budget: u64,
    ) -> Self {
        Self::MemoryBudget {
            name: name.to_owned(),
            rule: rule.into(),
            needed,
            budget,
        }
    }

    /// The argument the error names.
    pub fn name(&self) -> &str {
        match self {
            Self::InvalidParameter { name, .. } | Self::InvalidInput { name, .. } => name,
            Self::Request { name, .. } | Self::MemoryBudget { name, .. } => name,
        }
    }

    /// The rule the argument broke, with the offending values.
    pub fn rule(&self) -> &str {
        match self {
            Self::InvalidParameter { rule, .. }
            | Self::InvalidInput { rule, .. }
            | Self::Request { rule, .. }
            | Self::MemoryBudget { rule, .. } => rule,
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
