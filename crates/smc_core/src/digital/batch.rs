//! Many sampled runs in parallel (rayon), metrics written in place: parameters and defects
//! are per-sample columns, as in [`crate::batch`]. Samples are independent (the noise seed is
//! a column), so results do not depend on the number of threads.

use crate::axis::Axis;
use crate::batch::{Column, OnInvalid, check_range};
use crate::cancel::{Cancel, Ran};
use crate::digital::backlash::{Backlash, Measured};
use crate::digital::config::Config;
use crate::digital::metrics::{MetricOptions, Metrics};
use crate::digital::observer::ObserverKind;
use crate::digital::sampled;
use crate::error::{CoreError, finite_input};
use nalgebra::Vector2;
use rayon::prelude::*;
use std::sync::{Mutex, PoisonError};

/// Samples per rayon task (a sampled run is long: small chunks balance well).
const CHUNK: usize = 16;

/// Status code of a valid run (the horizon was reached), as [`crate::RunStatus::End`].
pub const STATUS_END: u8 = 0;
/// Status code of an invalid row, as [`crate::RunStatus::Invalid`].
pub const STATUS_INVALID: u8 = 4;

/// The per-sample inputs of a digital batch (absolute initial states).
#[derive(Debug, Clone, Copy)]
pub struct DigitalInputs<'a> {
    /// Initial position.
    pub x1: Column<'a>,
    /// Initial velocity.
    pub x2: Column<'a>,
    /// `b`, 1/s.
    pub b: Column<'a>,
    /// `alpha`.
    pub alpha: Column<'a>,
    /// `beta`.
    pub beta: Column<'a>,
    /// `d`.
    pub d: Column<'a>,
    /// Constant target `xd`.
    pub target: Column<'a>,
    /// Sample period `h`, s.
    pub period: Column<'a>,
    /// Encoder counts per revolution (0: unquantized; otherwise an integer >= 1).
    pub counts: Column<'a>,
    /// Coulomb friction level.
    pub coulomb: Column<'a>,
    /// Backlash half-width (0: rigid; the load fraction and measured body are [`Shared`]).
    pub backlash: Column<'a>,
    /// Measurement noise standard deviation.
    pub noise_std: Column<'a>,
    /// One-sample delay flag (0 or 1).
    pub delay: Column<'a>,
    /// Observer code ([`ObserverKind`] as `u8`).
    pub observer: Column<'a>,
    /// Noise seed (an integer in `[0, 2^53]`).
    pub seed: Column<'a>,
}

fn get(c: Column<'_>, i: usize) -> f64 {
    match c {
        Column::Scalar(v) => v,
        Column::Values(v) => v[i],
    }
}

/// An integer in `[lo, 2^53]` stored in a float column.
fn integer(name: &'static str, v: f64, lo: f64) -> Result<u64, CoreError> {
    if v.is_finite() && v.fract() == 0.0 && v >= lo && v <= 9_007_199_254_740_992.0 {
        Ok(v as u64)
    } else {
        Err(CoreError::input(
            name,
            format!("must be an integer >= {lo}, got {v}"),
        ))
    }
}

impl<'a> DigitalInputs<'a> {
    /// Names of the columns (the names [`DigitalInputs::from_named`] takes), in the order of
    /// the fields.
    pub const NAMES: [&'static str; 15] = [
        "x1",
        "x2",
        "b",
        "alpha",
        "beta",
        "d",
        "target",
        "period",
        "counts_per_rev",
        "coulomb",
        "backlash",
        "noise_std",
        "delay",
        "observer",
        "seed",
    ];

    /// The inputs from columns named as in [`DigitalInputs::NAMES`] (any order).
    ///
    /// # Errors
    /// A name that is not a column, a column given twice, or a column missing (named
    /// `inputs`, the columns listed).
    pub fn from_named(columns: &[(&str, Column<'a>)]) -> Result<Self, CoreError> {
        let listed = || Self::NAMES.join(", ");
        let mut found: [Option<Column<'a>>; 15] = [None; 15];
        for &(name, column) in columns {
            let Some(i) = Self::NAMES.iter().position(|n| *n == name) else {
                return Err(CoreError::input(
                    "inputs",
                    format!("{name:?} is not a column (the columns are {})", listed()),
                ));
            };
            if found[i].replace(column).is_some() {
                return Err(CoreError::input(
                    "inputs",
                    format!("column {name:?} is given twice"),
                ));
            }
        }
        let mut get = |i: usize| {
            found[i].take().ok_or_else(|| {
                CoreError::input(
                    "inputs",
                    format!(
                        "column {:?} is missing (the columns are {})",
                        Self::NAMES[i],
                        listed()
                    ),
                )
            })
        };
        Ok(Self {
            x1: get(0)?,
            x2: get(1)?,
            b: get(2)?,
            alpha: get(3)?,
            beta: get(4)?,
            d: get(5)?,
            target: get(6)?,
            period: get(7)?,
            counts: get(8)?,
            coulomb: get(9)?,
            backlash: get(10)?,
            noise_std: get(11)?,
            delay: get(12)?,
            observer: get(13)?,
            seed: get(14)?,
        })
    }

    fn columns(&self) -> [(&'static str, Column<'_>); 15] {
        let c = [
            self.x1,
            self.x2,
            self.b,
            self.alpha,
            self.beta,
            self.d,
            self.target,
            self.period,
            self.counts,
            self.coulomb,
            self.backlash,
            self.noise_std,
            self.delay,
            self.observer,
            self.seed,
        ];
        std::array::from_fn(|i| (Self::NAMES[i], c[i]))
    }

    /// Number of samples (1 if every column is a scalar).
    ///
    /// # Errors
    /// Per-sample columns of different lengths.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> Result<usize, CoreError> {
        Ok(self.rows()?.unwrap_or(1))
    }

    /// The common length of the per-sample columns, `None` if every column is a scalar.
    ///
    /// # Errors
    /// Per-sample columns of different lengths.
    pub fn rows(&self) -> Result<Option<usize>, CoreError> {
        let mut n: Option<(&str, usize)> = None;
        for (name, c) in self.columns() {
            if let Column::Values(v) = c {
                match n {
                    Some((first, m)) if m != v.len() => {
                        return Err(CoreError::input(
                            "inputs",
                            format!("{first} has {m} samples but {name} has {}", v.len()),
                        ));
                    }
                    None => n = Some((name, v.len())),
                    _ => {}
                }
            }
        }
        Ok(n.map(|(_, m)| m))
    }

    /// Sample `i`: its configuration (the columns, and `shared` for the rest), start and
    /// target.
    ///
    /// # Errors
    /// Any invalid value, named.
    pub fn sample(
        &self,
        i: usize,
        shared: &Shared,
    ) -> Result<(Config, Vector2<f64>, f64), CoreError> {
        let axis = Axis::new(
            get(self.b, i),
            get(self.alpha, i),
            get(self.beta, i),
            get(self.d, i),
        )?;
        let counts = integer("counts_per_rev", get(self.counts, i), 0.0)?;
        let delay = get(self.delay, i);
        if delay != 0.0 && delay != 1.0 {
            return Err(CoreError::input(
                "delay",
                format!("must be 0 or 1, got {delay}"),
            ));
        }
        let code = integer("observer", get(self.observer, i), 0.0)?;
        let observer = u8::try_from(code)
            .ok()
            .and_then(ObserverKind::from_code)
            .ok_or_else(|| CoreError::input("observer", format!("unknown observer code {code}")))?;
        let delta = get(self.backlash, i);
        let backlash = if delta == 0.0 {
            None
        } else {
            Some(Backlash::new(delta, shared.load_fraction, shared.measured)?)
        };
        let cfg = Config {
            axis,
            backlash,
            period: get(self.period, i),
            observer,
            counts_per_rev: (counts > 0).then_some(counts),
            noise_std: get(self.noise_std, i),
            seed: integer("seed", get(self.seed, i), 0.0)?,
            delay: delay == 1.0,
            coulomb: get(self.coulomb, i),
            gain: shared.gain,
            u_max: shared.u_max,
            max_samples: shared.max_samples,
        };
        let target = finite_input("target", get(self.target, i))?;
        let x0 = Vector2::new(
            finite_input("x1", get(self.x1, i))?,
            finite_input("x2", get(self.x2, i))?,
        );
        Ok((cfg, x0, target))
    }
}

/// The settings every row of a digital batch shares (the columns give the rest of each
/// row's [`Config`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shared {
    /// Observer gain `K`.
    pub gain: [f64; 2],
    /// Actuator saturation (`None`: none).
    pub u_max: Option<f64>,
    /// Bound on the number of samples of each row.
    pub max_samples: u64,
    /// The load's share of the inertia, for the rows with backlash.
    pub load_fraction: f64,
    /// The body measured in the rows with backlash.
    pub measured: Measured,
}

impl Shared {
    /// Shared settings, the load fraction checked whether or not a row has backlash (the
    /// gain and `u_max` are checked with each row's configuration).
    ///
    /// # Errors
    /// `load_fraction` not in `(0, 1)`.
    pub fn new(
        gain: [f64; 2],
        u_max: Option<f64>,
        max_samples: u64,
        load_fraction: f64,
        measured: Measured,
    ) -> Result<Self, CoreError> {
        Backlash::new(0.0, load_fraction, measured)?;
        Ok(Self {
            gain,
            u_max,
            max_samples,
            load_fraction,
            measured,
        })
    }

    /// The settings of `config` that a batch shares (the load fraction and measured body of
    /// its backlash, or 0.5 and the motor).
    pub fn of(config: &Config) -> Self {
        let (load_fraction, measured) = config
            .backlash
            .map_or((0.5, Measured::Motor), |b| (b.load_fraction, b.measured));
        Self {
            gain: config.gain,
            u_max: config.u_max,
            max_samples: config.max_samples,
            load_fraction,
            measured,
        }
    }
}

/// What every sample of a digital batch shares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DigitalOptions {
    /// Shared settings; the per-sample columns give the rest.
    pub shared: Shared,
    /// Horizon, s.
    pub t_end: f64,
    /// Window and cruise band of the metrics.
    pub metrics: MetricOptions,
}

/// Runs samples `start .. start + status.len()` into `metrics` (streamed: each run's metrics
/// are computed period by period, nothing of the run is stored, so memory does not grow with
/// the number of samples; `max_samples` still bounds each row's time) (row-major,
/// [`Metrics::LEN`] values per sample, order of [`Metrics::NAMES`]) and `status`, in parallel,
/// until `cancel` is set: it is polled before every sample and inside each run (every
/// [`sampled::CANCEL_EVERY`] periods); a run that sees it stops and its row is left untouched,
/// as are the rows not started. Returns exactly the rows that ran ([`Ran`], relative to
/// `start`), whose outputs are those of an uncancelled call.
///
/// # Errors
/// Output slices of inconsistent lengths, a range outside the inputs, and with
/// [`OnInvalid::Raise`] the error of the first invalid sample that ran (naming its index).
pub fn run_into(
    inputs: &DigitalInputs<'_>,
    start: usize,
    opts: &DigitalOptions,
    metrics: &mut [f64],
    status: &mut [u8],
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<Ran, CoreError> {
    let n = status.len();
    if metrics.len() != n * Metrics::LEN {
        return Err(CoreError::input(
            "outputs",
            format!(
                "metrics must hold {} values per sample status ({} for {n}), got {}",
                Metrics::LEN,
                n * Metrics::LEN,
                metrics.len()
            ),
        ));
    }
    check_range(start, n, inputs.rows()?)?;
    let pieces = Mutex::new(Vec::new());
    let first_bad = metrics
        .par_chunks_mut(CHUNK * Metrics::LEN)
        .zip(status.par_chunks_mut(CHUNK))
        .enumerate()
        .filter_map(|(c, (m, s))| {
            let mut bad = None;
            let mut ran = s.len();
            for j in 0..s.len() {
                if cancel.is_cancelled() {
                    ran = j;
                    break;
                }
                let i = start + c * CHUNK + j;
                let res = inputs
                    .sample(i, &opts.shared)
                    .and_then(|(cfg, x0, target)| {
                        sampled::simulate_metrics(
                            &cfg,
                            x0,
                            opts.t_end,
                            &target,
                            &opts.metrics,
                            cancel,
                        )
                    });
                let row = &mut m[j * Metrics::LEN..(j + 1) * Metrics::LEN];
                match res {
                    Ok(Some(m)) => {
                        row.copy_from_slice(&m.to_array());
                        s[j] = STATUS_END;
                    }
                    Ok(None) => {
                        // Cancelled inside the run: this row did not run.
                        ran = j;
                        break;
                    }
                    Err(e) => {
                        row.fill(f64::NAN);
                        s[j] = STATUS_INVALID;
                        if bad.is_none() {
                            bad = Some((i, e));
                        }
                    }
                }
            }
            pieces
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(c * CHUNK..c * CHUNK + ran);
            bad
        })
        .min_by_key(|(i, _)| *i);
    match (first_bad, on_invalid) {
        (Some((i, e)), OnInvalid::Raise) => Err(CoreError::input(
            "inputs",
            format!("row {i} is invalid: {e}"),
        )),
        _ => Ok(Ran::from_pieces(
            pieces.into_inner().unwrap_or_else(PoisonError::into_inner),
            n,
        )),
    }
}
