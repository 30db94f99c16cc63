//! `DigitalConfig`: the configuration of a digital run as the core holds it, built from
//! named settings (the observer and measured body parsed by the core) and pickled as them.

use crate::to_py;
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use smc_core::Axis;
use smc_core::digital::{Backlash, Config, Measured, ObserverKind};

/// The configuration of a digital run (`smc_core::digital::Config`): the axis
/// `(b, alpha, beta, d)` and the settings, the names parsed and the axis and backlash built
/// by the core (which checks the rest when a run starts). Pickles as its arguments.
#[pyclass(frozen, eq, module = "cruise_smc._core", name = "DigitalConfig")]
#[derive(Debug, Clone, PartialEq)]
pub struct PyConfig {
    pub(super) config: Config,
    load_fraction: f64,
    measure: Measured,
}

#[pymethods]
impl PyConfig {
    #[new]
    #[pyo3(signature = (b, alpha, beta, d, period, observer, gain, counts_per_rev, noise_std, seed, delay, u_max, coulomb, backlash, load_fraction, measure, max_samples))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        b: f64,
        alpha: f64,
        beta: f64,
        d: f64,
        period: f64,
        observer: &str,
        gain: (f64, f64),
        counts_per_rev: Option<u64>,
        noise_std: f64,
        seed: u64,
        delay: bool,
        u_max: Option<f64>,
        coulomb: f64,
        backlash: Option<f64>,
        load_fraction: f64,
        measure: &str,
        max_samples: u64,
    ) -> PyResult<Self> {
        let axis = Axis::new(b, alpha, beta, d).map_err(to_py)?;
        let measured = Measured::from_name(measure).map_err(to_py)?;
        let backlash = backlash
            .map(|delta| Backlash::new(delta, load_fraction, measured))
            .transpose()
            .map_err(to_py)?;
        let config = Config {
            axis,
            period,
            observer: ObserverKind::from_name(observer).map_err(to_py)?,
            gain: [gain.0, gain.1],
            counts_per_rev,
            noise_std,
            seed,
            delay,
            u_max,
            coulomb,
            backlash,
            max_samples,
        };
        Ok(Self {
            config,
            load_fraction,
            measure: measured,
        })
    }

    #[getter]
    fn b(&self) -> f64 {
        self.config.axis.b()
    }
    #[getter]
    fn alpha(&self) -> f64 {
        self.config.axis.alpha()
    }
    #[getter]
    fn beta(&self) -> f64 {
        self.config.axis.beta()
    }
    #[getter]
    fn d(&self) -> f64 {
        self.config.axis.d()
    }
    #[getter]
    fn period(&self) -> f64 {
        self.config.period
    }
    #[getter]
    fn observer(&self) -> &'static str {
        self.config.observer.name()
    }
    #[getter]
    fn gain(&self) -> (f64, f64) {
        (self.config.gain[0], self.config.gain[1])
    }
    #[getter]
    fn counts_per_rev(&self) -> Option<u64> {
        self.config.counts_per_rev
    }
    #[getter]
    fn noise_std(&self) -> f64 {
        self.config.noise_std
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.config.seed
    }
    #[getter]
    fn delay(&self) -> bool {
        self.config.delay
    }
    #[getter]
    fn u_max(&self) -> Option<f64> {
        self.config.u_max
    }
    #[getter]
    fn coulomb(&self) -> f64 {
        self.config.coulomb
    }
    #[getter]
    fn backlash(&self) -> Option<f64> {
        self.config.backlash.map(|b| b.delta)
    }
    #[getter]
    fn load_fraction(&self) -> f64 {
        self.load_fraction
    }
    #[getter]
    fn measure(&self) -> &'static str {
        self.measure.name()
    }
    #[getter]
    fn max_samples(&self) -> u64 {
        self.config.max_samples
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let c = slf.get();
        let args = [
            c.b().into_bound_py_any(py)?,
            c.alpha().into_bound_py_any(py)?,
            c.beta().into_bound_py_any(py)?,
            c.d().into_bound_py_any(py)?,
            c.period().into_bound_py_any(py)?,
            c.observer().into_bound_py_any(py)?,
            c.gain().into_bound_py_any(py)?,
            c.counts_per_rev().into_bound_py_any(py)?,
            c.noise_std().into_bound_py_any(py)?,
            c.seed().into_bound_py_any(py)?,
            c.delay().into_bound_py_any(py)?,
            c.u_max().into_bound_py_any(py)?,
            c.coulomb().into_bound_py_any(py)?,
            c.backlash().into_bound_py_any(py)?,
            c.load_fraction().into_bound_py_any(py)?,
            c.measure().into_bound_py_any(py)?,
            c.max_samples().into_bound_py_any(py)?,
        ];
        PyTuple::new(
            py,
            [
                slf.get_type().into_any(),
                PyTuple::new(py, args)?.into_any(),
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "DigitalConfig(b={}, alpha={}, beta={}, d={}, period={}, observer={:?}, ...)",
            self.b(),
            self.alpha(),
            self.beta(),
            self.d(),
            self.period(),
            self.observer()
        )
    }
}
