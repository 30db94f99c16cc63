//! Named results across the boundary: the outcomes of one exact run ([`Outcome`]) and of a
//! slice of a batch ([`BatchOutcomes`]), as frozen objects whose scalars are attributes and
//! whose arrays are read-only numpy arrays made once, when the result is made.

use crate::arrays::readonly;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use smc_core::batch::BatchOutputs;
use smc_core::cancel::Ran;

/// The outcomes of one exact run (`smc_core::outcome::Outcome`): times in s, NaN for what did
/// not happen within the run; the final state in error coordinates.
#[pyclass(frozen, module = "cruise_smc._core", get_all)]
pub struct Outcome {
    /// Basin code of the first landing (255: undecided).
    basin: u8,
    /// Time of the first `slide_start` (0 for a start on a sliding line).
    time_to_cruise: f64,
    /// Time spent sliding, once the slide has ended within the run.
    cruise_duration: f64,
    /// First time in `Sigma00`.
    arrival_time: f64,
    /// The certified settling instant.
    settle_time: f64,
    /// Number of `switch` events.
    n_switches: u64,
    /// Time of the last event.
    t_final: f64,
    /// Final error position.
    e1_final: f64,
    /// Final error velocity.
    e2_final: f64,
    /// How the run stopped (`RunStatus` name).
    status: &'static str,
}

impl From<&smc_core::Outcome> for Outcome {
    fn from(o: &smc_core::Outcome) -> Self {
        Self {
            basin: o.basin,
            time_to_cruise: o.time_to_cruise,
            cruise_duration: o.cruise_duration,
            arrival_time: o.arrival_time,
            settle_time: o.settle_time,
            n_switches: o.n_switches,
            t_final: o.t_final,
            e1_final: o.e_final[0],
            e2_final: o.e_final[1],
            status: o.status.name(),
        }
    }
}

#[pymethods]
impl Outcome {
    fn __repr__(&self) -> String {
        format!(
            "Outcome(status='{}', basin={}, time_to_cruise={}, cruise_duration={}, \
             arrival_time={}, settle_time={}, n_switches={}, t_final={}, e1_final={}, \
             e2_final={})",
            self.status,
            self.basin,
            self.time_to_cruise,
            self.cruise_duration,
            self.arrival_time,
            self.settle_time,
            self.n_switches,
            self.t_final,
            self.e1_final,
            self.e2_final
        )
    }
}

/// The outcomes of samples `start .. start + len` of a batch (`smc_core::batch::run_into`):
/// one read-only array per outcome, the ranges of rows that ran (relative to `start`; the
/// other rows hold the core's initial values and are not results) and whether Ctrl-C stopped
/// the call.
#[pyclass(frozen, module = "cruise_smc._core", get_all)]
pub struct BatchOutcomes {
    /// Basin codes (uint8).
    basin: Py<PyArray1<u8>>,
    /// Time to cruise, s.
    time_to_cruise: Py<PyArray1<f64>>,
    /// Time spent sliding, s.
    cruise_duration: Py<PyArray1<f64>>,
    /// Arrival time in `Sigma00`, s.
    arrival_time: Py<PyArray1<f64>>,
    /// Settle time, s.
    settle_time: Py<PyArray1<f64>>,
    /// Number of switches (uint64).
    n_switches: Py<PyArray1<u64>>,
    /// Time of the last event, s.
    t_final: Py<PyArray1<f64>>,
    /// Final absolute position.
    x1_final: Py<PyArray1<f64>>,
    /// Final velocity.
    x2_final: Py<PyArray1<f64>>,
    /// `RunStatus` codes (uint8).
    status: Py<PyArray1<u8>>,
    /// With gradients: `GRADIENT_ROW` values per sample (the outcome gradients, then their
    /// flags as small integers), flat; else `None`.
    gradients: Option<Py<PyArray1<f64>>>,
    /// The rows that ran, as half-open `(lo, hi)` ranges, sorted.
    ran: Py<PyTuple>,
    /// Whether Ctrl-C stopped the call (then some rows did not run).
    interrupted: bool,
}

fn array<T: numpy::Element>(py: Python<'_>, v: Vec<T>) -> PyResult<Py<PyArray1<T>>> {
    readonly(v.into_pyarray(py)).map(Bound::unbind)
}

impl BatchOutcomes {
    pub(crate) fn new(
        py: Python<'_>,
        out: BatchOutputs,
        gradients: Option<Vec<f64>>,
        ran: &Ran,
        interrupted: bool,
    ) -> PyResult<Self> {
        let ranges = PyTuple::new(py, ran.ranges.iter().map(|r| (r.start, r.end)))?;
        Ok(Self {
            basin: array(py, out.basin)?,
            time_to_cruise: array(py, out.time_to_cruise)?,
            cruise_duration: array(py, out.cruise_duration)?,
            arrival_time: array(py, out.arrival_time)?,
            settle_time: array(py, out.settle_time)?,
            n_switches: array(py, out.n_switches)?,
            t_final: array(py, out.t_final)?,
            x1_final: array(py, out.x1_final)?,
            x2_final: array(py, out.x2_final)?,
            status: array(py, out.status)?,
            gradients: gradients.map(|g| array(py, g)).transpose()?,
            ran: ranges.unbind(),
            interrupted,
        })
    }
}

#[pymethods]
impl BatchOutcomes {
    /// Number of rows.
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        self.basin.bind(py).len()
    }

    /// Number of rows that ran.
    #[getter]
    fn count(&self, py: Python<'_>) -> PyResult<usize> {
        let mut n = 0;
        for r in self.ran.bind(py).iter() {
            let (lo, hi): (usize, usize) = r.extract()?;
            n += hi - lo;
        }
        Ok(n)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "BatchOutcomes(rows={}, ran={}, interrupted={}, gradients={})",
            self.__len__(py)?,
            self.count(py)?,
            if self.interrupted { "True" } else { "False" },
            if self.gradients.is_some() {
                "True"
            } else {
                "False"
            }
        ))
    }
}
