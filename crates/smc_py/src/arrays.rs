//! The numpy arrays of a run object: copies made once, on first access, and read-only (the
//! held run is the truth; the workspace forbids the unsafe code borrowed views would need).

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;

/// Marks a new array read-only (`flags.writeable = False`).
pub(crate) fn readonly<T>(a: Bound<'_, T>) -> PyResult<Bound<'_, T>> {
    a.as_any().getattr("flags")?.setattr("writeable", false)?;
    Ok(a)
}

/// The array held in `cell`, made by `make` (and marked read-only) on first access.
pub(crate) fn lazy<'py, T>(
    py: Python<'py>,
    cell: &PyOnceLock<Py<T>>,
    make: impl FnOnce() -> Bound<'py, T>,
) -> PyResult<Bound<'py, T>> {
    lazy_try(py, cell, || Ok(make()))
}

/// [`lazy`] for a `make` that can fail.
pub(crate) fn lazy_try<'py, T>(
    py: Python<'py>,
    cell: &PyOnceLock<Py<T>>,
    make: impl FnOnce() -> PyResult<Bound<'py, T>>,
) -> PyResult<Bound<'py, T>> {
    cell.get_or_try_init(py, || make().and_then(readonly).map(Bound::unbind))
        .map(|a| a.bind(py).clone())
}

/// The optional array in `cell` (e.g. `None` without backlash), made on first access.
pub(crate) fn lazy_opt<'py, T>(
    py: Python<'py>,
    cell: &PyOnceLock<Option<Py<T>>>,
    make: impl FnOnce() -> Option<Bound<'py, T>>,
) -> PyResult<Option<Bound<'py, T>>> {
    cell.get_or_try_init(py, || {
        make().map(|a| readonly(a).map(Bound::unbind)).transpose()
    })
    .map(|a| a.as_ref().map(|a| a.bind(py).clone()))
}
