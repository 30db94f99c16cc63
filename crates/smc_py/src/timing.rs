//! The Rust comparators of `benches/bench_binding.py`: each loops one call of `smc_core`,
//! the call a Rust program makes for what a Python entry point does, `number` times with the
//! GIL released, and returns the seconds per call. They run in the benchmark's process, on
//! its machine and at its moment, so that the ratio Python / Rust of one run is meaningful on
//! a shared machine. Not part of the package's API (the names start with `_time_`).

use crate::{axis, column, to_py};
use nalgebra::Vector2;
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use smc_core::batch::{self, BatchInputs, BatchOutputs, Column, OnInvalid, RunOptions};
use smc_core::cancel::NEVER;
use smc_core::strided::{Strided, StridedInputs};
use smc_core::{Options, Trajectory};
use std::hint::black_box;
use std::time::Instant;

/// Seconds per call of `f`, over `number` calls with the GIL released.
fn per_call<E: Send>(
    py: Python<'_>,
    number: usize,
    f: impl Fn() -> Result<(), E> + Send + Sync,
) -> Result<f64, E> {
    let n = number.max(1);
    py.detach(|| {
        let start = Instant::now();
        for _ in 0..n {
            f()?;
        }
        Ok(start.elapsed().as_secs_f64() / n as f64)
    })
}

/// Seconds per `smc_core::Trajectory::simulate(axis, (x1, x2), Options::new(t_end, None,
/// max_events))`, the axis and options made once (criterion's
/// `torsional_trajectory/76_events_collected` for Example 9).
#[pyfunction]
#[pyo3(name = "_time_simulate")]
pub(crate) fn time_simulate(
    py: Python<'_>,
    params: (f64, f64, f64, f64),
    x0: (f64, f64),
    t_end: f64,
    max_events: u64,
    number: usize,
) -> PyResult<f64> {
    let (b, alpha, beta, d) = params;
    let a = axis(b, alpha, beta, d)?;
    let opts = Options::new(Some(t_end), None, max_events).map_err(to_py)?;
    per_call(py, number, || {
        Trajectory::simulate(a, black_box(Vector2::new(x0.0, x0.1)), opts).map(black_box)?;
        Ok(())
    })
    .map_err(to_py)
}

/// Seconds per batch of the starts `(x1, x2)` (equal lengths) on the axis `params`, target 0,
/// up to `t_end`: `BatchOutputs::new(n)` and `smc_core::batch::run_into` on `threads`
/// threads (`None`: the global pool).
#[pyfunction]
#[pyo3(name = "_time_run_batch")]
#[allow(clippy::needless_pass_by_value)]
pub(crate) fn time_run_batch(
    py: Python<'_>,
    x1: PyReadonlyArray1<'_, f64>,
    x2: PyReadonlyArray1<'_, f64>,
    params: (f64, f64, f64, f64),
    t_end: f64,
    threads: Option<usize>,
    number: usize,
) -> PyResult<f64> {
    let (b, alpha, beta, d) = params;
    let inputs = BatchInputs {
        x1: column("x1", &x1)?,
        x2: column("x2", &x2)?,
        b: Column::Scalar(b),
        alpha: Column::Scalar(alpha),
        beta: Column::Scalar(beta),
        d: Column::Scalar(d),
        target: Column::Scalar(0.0),
    };
    let n = inputs.len().map_err(to_py)?;
    let opts =
        RunOptions::new(Some(t_end), None, false, smc_core::DEFAULT_MAX_EVENTS).map_err(to_py)?;
    per_call(py, number, || {
        let mut out = BatchOutputs::new(n);
        batch::with_threads(threads, || {
            batch::run_into(&inputs, 0, out.slices(), &opts, OnInvalid::Raise, &NEVER)
        })??;
        black_box(&out);
        Ok(())
    })
    .map_err(to_py)
}

/// Seconds per classification of the starts `(x1, x2)` (equal lengths) on the axis
/// `params`, target 0: the labels allocated and `smc_core::strided::classify_into` on
/// `threads` threads (`None`: the global pool).
#[pyfunction]
#[pyo3(name = "_time_classify")]
#[allow(clippy::needless_pass_by_value)]
pub(crate) fn time_classify(
    py: Python<'_>,
    x1: PyReadonlyArray1<'_, f64>,
    x2: PyReadonlyArray1<'_, f64>,
    params: (f64, f64, f64, f64),
    threads: Option<usize>,
    number: usize,
) -> PyResult<f64> {
    let (b, alpha, beta, d) = params;
    let (x1, x2) = (
        crate::exact::slice("x1", &x1)?,
        crate::exact::slice("x2", &x2)?,
    );
    let p = [b, alpha, beta, d, 0.0];
    let scalar = |k: usize| Strided::scalar(&p[k..=k], 1);
    let inputs = StridedInputs {
        shape: vec![x1.len()],
        columns: [
            Strided::new(x1, vec![1]),
            Strided::new(x2, vec![1]),
            scalar(0),
            scalar(1),
            scalar(2),
            scalar(3),
            scalar(4),
        ],
    };
    let n = inputs.len().map_err(to_py)?;
    per_call(py, number, || {
        let mut labels = vec![smc_core::basin::UNDECIDED; n];
        batch::with_threads(threads, || {
            smc_core::strided::classify_into(&inputs, 0, &mut labels, OnInvalid::Raise, &NEVER)
        })??;
        black_box(&labels);
        Ok(())
    })
    .map_err(to_py)
}
