//! The core's errors as Python exceptions: one class of `cruise_smc.errors` per
//! [`CoreError`] variant, each a `ValueError`, with the variant's fields as attributes
//! (`InvalidParameter` → `InvalidParameterError(name, rule)`, `InvalidInput` and `Request` →
//! `InvalidInputError(name, rule)`, `MemoryBudget` → `MemoryBudgetError(name, rule, needed,
//! budget)`). The message is the core's `Display`.

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use smc_core::CoreError;

/// The module that defines the classes, imported once.
static ERRORS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The Python exception of a core error.
#[allow(clippy::needless_pass_by_value)] // used as `map_err(to_py)`
pub(crate) fn to_py(err: CoreError) -> PyErr {
    Python::attach(|py| exception(py, &err).unwrap_or_else(|e| e))
}

/// A core error for a binding-level input problem (a non-contiguous array, mismatched
/// lengths), as its Python exception.
pub(crate) fn input_error(name: &str, rule: impl Into<String>) -> PyErr {
    to_py(CoreError::Request {
        name: name.to_owned(),
        rule: rule.into(),
    })
}

fn exception(py: Python<'_>, err: &CoreError) -> PyResult<PyErr> {
    let module =
        ERRORS.get_or_try_init(py, || py.import("cruise_smc.errors").map(Bound::unbind))?;
    let module = module.bind(py);
    let value = match err {
        CoreError::InvalidParameter { name, rule } => module
            .getattr("InvalidParameterError")?
            .call1((*name, rule.as_str()))?,
        CoreError::InvalidInput { name, rule } => module
            .getattr("InvalidInputError")?
            .call1((*name, rule.as_str()))?,
        CoreError::Request { name, rule } => module
            .getattr("InvalidInputError")?
            .call1((name.as_str(), rule.as_str()))?,
        CoreError::MemoryBudget {
            name,
            rule,
            needed,
            budget,
        } => module.getattr("MemoryBudgetError")?.call1((
            name.as_str(),
            rule.as_str(),
            *needed,
            *budget,
        ))?,
    };
    Ok(PyErr::from_value(value))
}
