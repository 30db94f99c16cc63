//! The target of the sampled controller, seen at the sampling instants only: `[xd, xd', xd'']`
//! at `t_k = k h` (index `k < n`) and at `t_end` (index `n`). A constant `xd` is the target
//! `[xd, 0, 0]` (and gives the metrics exact in-period bounds); a [`Cosine`] is evaluated at
//! the instants; a [`Table`] holds values computed elsewhere (e.g. by Python).

use crate::error::CoreError;
use crate::tracking::{Cosine, Reference};

/// The reference at the sampling instants: index `k < n` is `t_k`, index `n` is `t_end`.
pub trait SampledReference {
    /// `[xd, xd', xd'']` at sample `k` (time `t`).
    fn at(&self, k: usize, t: f64) -> [f64; 3];
    /// `Some(xd)` for a constant target (exact in-period error bounds are then available).
    fn constant(&self) -> Option<f64> {
        None
    }
    /// Whether the reference is a table held beside the run (its bytes count in the run's
    /// memory: [`crate::digital::sizing::TABLE_BYTES_PER_SAMPLE`] per instant).
    fn tabulated(&self) -> bool {
        false
    }
    /// Checks that the reference covers `instants` instants (the samples and `t_end`).
    ///
    /// # Errors
    /// A table of another length.
    fn check(&self, instants: usize) -> Result<(), CoreError> {
        let _ = instants;
        Ok(())
    }
}

impl SampledReference for f64 {
    fn at(&self, _k: usize, _t: f64) -> [f64; 3] {
        [*self, 0.0, 0.0]
    }
    fn constant(&self) -> Option<f64> {
        Some(*self)
    }
}

impl SampledReference for Cosine {
    fn at(&self, _k: usize, t: f64) -> [f64; 3] {
        [self.position(t), self.velocity(t), self.acceleration(t)]
    }
}

/// A reference tabulated at the sampling instants and `t_end` (e.g. evaluated by Python).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    values: Vec<[f64; 3]>,
}

impl Table {
    /// `values[k] = [xd, xd', xd'']` at `t_k` for `k < n`, and at `t_end` for `k = n`.
    ///
    /// # Errors
    /// Non-finite values.
    pub fn new(values: Vec<[f64; 3]>) -> Result<Self, CoreError> {
        if values.iter().flatten().any(|v| !v.is_finite()) {
            return Err(CoreError::input("reference", "values must be finite"));
        }
        Ok(Self { values })
    }

    /// The table of a row-major buffer of `columns` values per instant (a 2-D array).
    ///
    /// # Errors
    /// Not 3 columns (`[xd, xd', xd'']`), or non-finite values.
    pub fn from_rows(flat: &[f64], columns: usize) -> Result<Self, CoreError> {
        if columns != 3 {
            return Err(CoreError::input(
                "reference",
                format!(
                    "must have shape (n + 1, 3): one row [xd, xd', xd''] per instant, got \
                     {columns} columns"
                ),
            ));
        }
        Self::new(flat.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect())
    }

    /// Number of tabulated instants.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// No instant tabulated.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

impl SampledReference for Table {
    fn at(&self, k: usize, _t: f64) -> [f64; 3] {
        self.values[k]
    }
    fn tabulated(&self) -> bool {
        true
    }
    fn check(&self, instants: usize) -> Result<(), CoreError> {
        if self.values.len() == instants {
            Ok(())
        } else {
            Err(CoreError::input(
                "reference",
                format!(
                    "needs one value per sampling instant and one at t_end ({instants}), got {}",
                    self.values.len()
                ),
            ))
        }
    }
}
