//! How long a sampled run is and how much memory its stored form takes.
//!
//! The samples are the instants `t_k = k h < t_end`, so a run over `[0, t_end]` with period
//! `h` has `n = ceil(t_end / h)` samples (a ratio that is an integer up to rounding counts as
//! that integer; at least one), and a stored run ([`crate::digital::DigitalRun`]) holds
//! `(n + 1) x` [`bytes_per_sample`] bytes: its samples and the state at `t_end`.

use crate::digital::config::Config;
use crate::error::{CoreError, finite_input};
use crate::memory::Budget;

/// Bytes a stored [`crate::digital::DigitalRun`] holds per sample: `t`, `y`, `u` (8 each),
/// `x`, `estimate` (16 each), `reference` (24), `envelope` (32) and `relay` (1); 16 more with
/// backlash.
pub const BYTES_PER_SAMPLE: u64 = 113;

/// Bytes more per sample of a stored run with backlash (the other body's state, `other`).
pub const BACKLASH_BYTES_PER_SAMPLE: u64 = 16;

/// Bytes per sample of the arrays a run makes when they are read (each a copy of the stored
/// run's: `t`, `y`, `u` 8 each, `x`, `estimate`, `e` 16 each, `reference` 24, `envelope` 32,
/// `relay` 1; [`BACKLASH_BYTES_PER_SAMPLE`] more with backlash, `other`), counted in the
/// memory budget with the stored run.
pub const ARRAY_BYTES_PER_SAMPLE: u64 = 129;

/// Bytes per instant of a tabulated reference ([`crate::digital::Table`]: `[xd, xd', xd'']`),
/// held beside the run while it runs.
pub const TABLE_BYTES_PER_SAMPLE: u64 = 24;

/// Number of sampling instants `k h < t_end` (at least 1).
///
/// # Errors
/// `t_end` or `period` not finite and positive, `period > t_end`, or more than `max_samples`.
pub fn sample_count(t_end: f64, period: f64, max_samples: u64) -> Result<usize, CoreError> {
    let t_end = finite_input("t_end", t_end)?;
    let period = finite_input("period", period)?;
    if period <= 0.0 {
        return Err(CoreError::input(
            "period",
            format!("the sample period must be > 0, got {period}"),
        ));
    }
    if t_end <= 0.0 {
        return Err(CoreError::input(
            "t_end",
            format!("must be > 0, got {t_end}"),
        ));
    }
    if period > t_end {
        return Err(CoreError::input(
            "period",
            format!("the sample period {period} is longer than the horizon t_end = {t_end}"),
        ));
    }
    // k h < t_end, with a ratio that is an integer up to rounding counted as that integer.
    let ratio = t_end / period;
    let n = (ratio * (1.0 - 4.0 * f64::EPSILON)).ceil().max(1.0);
    if n > max_samples as f64 {
        return Err(CoreError::input(
            "period",
            format!(
                "t_end/period needs {n:.0} samples (a stored run holds {BYTES_PER_SAMPLE} B per \
                 sample: {:.3e} bytes), more than max_samples = {max_samples}: use a longer \
                 `period`, a shorter `t_end` or raise `max_samples`",
                n * BYTES_PER_SAMPLE as f64
            ),
        ));
    }
    Ok(n as usize)
}

/// Bytes a run of `config` takes per sample once its arrays are read: the stored run's
/// [`BYTES_PER_SAMPLE`] and the arrays' [`ARRAY_BYTES_PER_SAMPLE`], each with
/// [`BACKLASH_BYTES_PER_SAMPLE`] more with backlash, and [`TABLE_BYTES_PER_SAMPLE`] with a
/// tabulated reference (`table`).
pub fn bytes_per_sample(config: &Config, table: bool) -> u64 {
    BYTES_PER_SAMPLE
        + ARRAY_BYTES_PER_SAMPLE
        + if config.backlash.is_some() {
            2 * BACKLASH_BYTES_PER_SAMPLE
        } else {
            0
        }
        + if table { TABLE_BYTES_PER_SAMPLE } else { 0 }
}

/// Checks, before a stored run starts, that its worst-case memory fits in `budget`: its
/// samples (`min(max_samples, t_end/period + 1)` bounds them: [`sample_count`] refuses more
/// than `max_samples`) plus the one at `t_end`, each of [`bytes_per_sample`] bytes. Returns
/// the bytes needed.
///
/// # Errors
/// As [`sample_count`]; above the budget, naming `t_end, period` (what sets the number of
/// samples), the bytes needed and the budget.
pub fn check_memory(
    config: &Config,
    t_end: f64,
    table: bool,
    budget: &Budget,
) -> Result<u128, CoreError> {
    let n = sample_count(t_end, config.period, config.max_samples)?;
    budget.check(
        "t_end, period",
        format_args!(
            "a digital run of {n} samples (t_end / period = {t_end} / {})",
            config.period
        ),
        u128::from(n as u64) + 1,
        bytes_per_sample(config, table),
    )
}
