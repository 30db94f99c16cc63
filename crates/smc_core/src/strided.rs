//! Basin labels of inputs broadcast by strides (numpy's rule), without per-sample arrays.
//!
//! A grid of starts is usually given as a row of `x1` values and a column of `x2` values
//! (shapes `(1, n)` and `(m, 1)`) with scalar parameters. [`StridedInputs`] keeps each input
//! as its own values and one element stride per dimension of the broadcast shape (0 along a
//! dimension it is broadcast over), so a label costs no materialised input and the output is
//! the only per-sample memory. Labels are [`crate::batch::classify`]'s, sample by sample.

use crate::axis::Axis;
use crate::basin::UNDECIDED;
use crate::batch::{OnInvalid, classify};
use crate::cancel::{Cancel, Ran};
use crate::error::{CoreError, finite_input};
use nalgebra::Vector2;
use rayon::prelude::*;
use std::sync::Mutex;

/// Samples per rayon task (as in [`crate::batch`]).
const CHUNK: usize = 4096;

/// One input: its values and, per dimension of the broadcast shape, the step in `values`
/// (0 along a broadcast dimension).
#[derive(Debug, Clone)]
pub struct Strided<'a> {
    values: &'a [f64],
    strides: Vec<usize>,
}

impl<'a> Strided<'a> {
    /// An input of `values` read with `strides` (elements, one per dimension of the shape).
    pub fn new(values: &'a [f64], strides: Vec<usize>) -> Self {
        Self { values, strides }
    }

    /// A scalar shared by every sample.
    pub fn scalar(values: &'a [f64], ndim: usize) -> Self {
        Self {
            values,
            strides: vec![0; ndim],
        }
    }

    fn is_scalar(&self) -> bool {
        self.strides.iter().all(|&s| s == 0)
    }
}

/// The seven inputs of a classification over one broadcast `shape` (row-major, the last
/// dimension fastest), in the order of [`crate::batch::BatchInputs`].
#[derive(Debug, Clone)]
pub struct StridedInputs<'a> {
    /// The broadcast shape.
    pub shape: Vec<usize>,
    /// `x1, x2, b, alpha, beta, d, target`.
    pub columns: [Strided<'a>; 7],
}

const NAMES: [&str; 7] = ["x1", "x2", "b", "alpha", "beta", "d", "target"];

impl StridedInputs<'_> {
    /// Number of samples, the product of the shape.
    ///
    /// # Errors
    /// The product overflows.
    pub fn len(&self) -> Result<usize, CoreError> {
        self.shape
            .iter()
            .try_fold(1usize, |n, &k| n.checked_mul(k))
            .ok_or_else(|| CoreError::input("shape", "the number of samples overflows"))
    }

    /// Whether the shape holds no sample.
    pub fn is_empty(&self) -> bool {
        self.shape.contains(&0)
    }

    /// Checks that every input has one stride per dimension, that its largest offset lies
    /// inside its values, and that every value a sample reads is finite.
    ///
    /// # Errors
    /// A stride list of the wrong length or an input too short for its strides, by name; then
    /// the first input (in the order `x1, x2, b, alpha, beta, d, target`) with a non-finite
    /// value, at the first flat sample index that reads one: `InvalidParameter` for the four
    /// parameters, `InvalidInput` for the others.
    pub fn validate(&self) -> Result<(), CoreError> {
        self.validate_strides()?;
        for (k, (name, col)) in NAMES.iter().zip(&self.columns).enumerate() {
            if col.values.iter().all(|v| v.is_finite()) {
                continue;
            }
            if let Some(bad) = self.first_non_finite(k) {
                return Err(crate::batch::non_finite(name, bad));
            }
        }
        Ok(())
    }

    /// The first flat sample index whose value of input `k` is not finite.
    fn first_non_finite(&self, k: usize) -> Option<usize> {
        let col = &self.columns[k];
        let mut idx = vec![0usize; self.shape.len()];
        for flat in 0..self.len().ok()? {
            let at: usize = col.strides.iter().zip(&idx).map(|(&s, &i)| s * i).sum();
            if !col.values[at].is_finite() {
                return Some(flat);
            }
            for (i, &n) in idx.iter_mut().zip(&self.shape).rev() {
                *i += 1;
                if *i < n {
                    break;
                }
                *i = 0;
            }
        }
        None
    }

    fn validate_strides(&self) -> Result<(), CoreError> {
        if self.is_empty() {
            return Ok(());
        }
        for (name, col) in NAMES.iter().zip(&self.columns) {
            if col.strides.len() != self.shape.len() {
                return Err(CoreError::input(
                    name,
                    format!(
                        "{} strides for a shape of {} dimensions",
                        col.strides.len(),
                        self.shape.len()
                    ),
                ));
            }
            let last = self
                .shape
                .iter()
                .zip(&col.strides)
                .try_fold(0usize, |acc, (&k, &s)| {
                    s.checked_mul(k - 1).and_then(|v| acc.checked_add(v))
                });
            if last.is_none_or(|l| l >= col.values.len()) {
                return Err(CoreError::input(
                    name,
                    format!(
                        "{} values are too few for its strides {:?} over the shape {:?}",
                        col.values.len(),
                        col.strides,
                        self.shape
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The axis shared by every sample, when the four parameters are scalars.
    fn shared_axis(&self) -> Option<Result<Axis, CoreError>> {
        let p = &self.columns[2..6];
        p.iter().all(Strided::is_scalar).then(|| {
            Axis::new(
                p[0].values[0],
                p[1].values[0],
                p[2].values[0],
                p[3].values[0],
            )
        })
    }
}

/// Offsets of the seven inputs at the multi-index `idx`.
fn offsets(inputs: &StridedInputs<'_>, idx: &[usize]) -> [usize; 7] {
    inputs.columns.each_ref().map(|c| {
        c.strides
            .iter()
            .zip(idx)
            .map(|(&s, &i)| s * i)
            .sum::<usize>()
    })
}

/// Labels of samples `start .. start + labels.len()` (flat, row-major) into `labels`, in
/// parallel on the current rayon pool, until `cancel` is set (polled before every sample).
/// The axis is validated once when the parameters are scalars; otherwise per sample, where
/// an invalid one is an error ([`OnInvalid::Raise`], the lowest row) or [`UNDECIDED`].
///
/// # Errors
/// Invalid inputs ([`StridedInputs::validate`]), rows past the shape, or an invalid sample
/// with [`OnInvalid::Raise`], as `invalid input inputs: row i is invalid: ...`.
pub fn classify_into(
    inputs: &StridedInputs<'_>,
    start: usize,
    labels: &mut [u8],
    on_invalid: OnInvalid,
    cancel: &Cancel,
) -> Result<Ran, CoreError> {
    inputs.validate()?;
    crate::batch::check_range(start, labels.len(), Some(inputs.len()?))?;
    let shared = match inputs.shared_axis() {
        Some(Ok(axis)) => Some(axis),
        Some(Err(err)) if on_invalid == OnInvalid::Raise => {
            return Err(CoreError::input(
                "inputs",
                format!("row {start} is invalid: {err}"),
            ));
        }
        _ => None,
    };
    let pieces = Mutex::new(Vec::new());
    let first_bad = labels
        .par_chunks_mut(CHUNK)
        .enumerate()
        .filter_map(|(k, chunk)| {
            let first = start + k * CHUNK;
            let (ran, bad) = classify_chunk(inputs, shared, first, chunk, cancel);
            pieces
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner)
                .push(k * CHUNK..k * CHUNK + ran);
            bad
        })
        .min_by_key(|(i, _)| *i);
    match (first_bad, on_invalid) {
        (Some((i, err)), OnInvalid::Raise) => Err(CoreError::input(
            "inputs",
            format!("row {i} is invalid: {err}"),
        )),
        _ => Ok(Ran::from_pieces(
            pieces
                .into_inner()
                .unwrap_or_else(std::sync::PoisonError::into_inner),
            labels.len(),
        )),
    }
}

/// One chunk from flat row `first`: how many samples ran and the first invalid one.
fn classify_chunk(
    inputs: &StridedInputs<'_>,
    shared: Option<Axis>,
    first: usize,
    chunk: &mut [u8],
    cancel: &Cancel,
) -> (usize, Option<(usize, CoreError)>) {
    let shape = &inputs.shape;
    // The multi-index of `first`, then counted up like an odometer (last dimension fastest).
    let mut idx = vec![0usize; shape.len()];
    let mut rest = first;
    for (i, &k) in idx.iter_mut().zip(shape).rev() {
        *i = rest % k;
        rest /= k;
    }
    let [c1, c2, cb, ca, cbeta, cd, ct] = &inputs.columns;
    let mut bad = None;
    for (j, label) in chunk.iter_mut().enumerate() {
        if cancel.is_cancelled() {
            return (j, bad);
        }
        let o = offsets(inputs, &idx);
        let sample = || -> Result<(Axis, Vector2<f64>), CoreError> {
            let axis = match shared {
                Some(axis) => axis,
                None => Axis::new(
                    cb.values[o[2]],
                    ca.values[o[3]],
                    cbeta.values[o[4]],
                    cd.values[o[5]],
                )?,
            };
            let target = finite_input("target", ct.values[o[6]])?;
            let x1 = finite_input("x1", c1.values[o[0]])?;
            let x2 = finite_input("x2", c2.values[o[1]])?;
            let e1 = crate::tracking::error_coordinate("x1 - target", x1, target)?;
            Ok((axis, Vector2::new(e1, x2)))
        };
        *label = match sample() {
            Ok((axis, e0)) => classify(axis, e0),
            Err(err) => {
                bad.get_or_insert((first + j, err));
                UNDECIDED
            }
        };
        for (i, &k) in idx.iter_mut().zip(shape).rev() {
            *i += 1;
            if *i < k {
                break;
            }
            *i = 0;
        }
    }
    (chunk.len(), bad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::{BatchInputs, Column};
    use crate::cancel::NEVER;

    #[test]
    fn a_broadcast_grid_labels_as_its_flat_samples() {
        let axis = Axis::new(0.05 / 0.0206, 0.1 / 0.0206, 1.0, 0.0).unwrap();
        let (n, m) = (37, 23);
        let g1: Vec<f64> = (0..n)
            .map(|k| -3.0 + 6.0 * (k as f64 + 0.5) / n as f64)
            .collect();
        let g2: Vec<f64> = (0..m)
            .map(|k| -3.0 + 6.0 * (k as f64 + 0.5) / m as f64)
            .collect();
        let (b, a, beta, d, t) = ([axis.b()], [axis.alpha()], [1.0], [0.0], [0.25]);
        let inputs = StridedInputs {
            shape: vec![m, n],
            columns: [
                Strided::new(&g1, vec![0, 1]),
                Strided::new(&g2, vec![1, 0]),
                Strided::scalar(&b, 2),
                Strided::scalar(&a, 2),
                Strided::scalar(&beta, 2),
                Strided::scalar(&d, 2),
                Strided::scalar(&t, 2),
            ],
        };
        let mut labels = vec![UNDECIDED; n * m];
        // Starting mid-grid: rows 5.. only.
        let ran = classify_into(&inputs, 5, &mut labels[5..], OnInvalid::Raise, &NEVER).unwrap();
        assert!(ran.is_complete());
        let x1: Vec<f64> = (0..n * m).map(|i| g1[i % n]).collect();
        let x2: Vec<f64> = (0..n * m).map(|i| g2[i / n]).collect();
        let flat = BatchInputs {
            x1: Column::Values(&x1),
            x2: Column::Values(&x2),
            b: Column::Scalar(axis.b()),
            alpha: Column::Scalar(axis.alpha()),
            beta: Column::Scalar(1.0),
            d: Column::Scalar(0.0),
            target: Column::Scalar(0.25),
        };
        for (i, &label) in labels.iter().enumerate().skip(5) {
            let (ax, e0, _) = flat.sample(i).unwrap();
            assert_eq!(label, classify(ax, e0), "row {i}");
        }
        assert_eq!(labels[..5], [UNDECIDED; 5]);
    }

    #[test]
    fn bad_strides_and_invalid_rows_are_named() {
        let mk = |x1: Strided<'static>, alpha: Strided<'static>| StridedInputs {
            shape: vec![2],
            columns: [
                x1,
                Strided::scalar(&[0.5], 1),
                Strided::scalar(&[2.0], 1),
                alpha,
                Strided::scalar(&[1.0], 1),
                Strided::scalar(&[0.0], 1),
                Strided::scalar(&[0.0], 1),
            ],
        };
        let short = mk(Strided::new(&[1.0], vec![1]), Strided::scalar(&[5.0], 1));
        let err = classify_into(&short, 0, &mut [0; 2], OnInvalid::Raise, &NEVER).unwrap_err();
        assert!(err.to_string().contains("x1"), "{err}");
        let rows = mk(
            Strided::new(&[1.0, 2.0], vec![1]),
            Strided::new(&[5.0, 0.5], vec![1]),
        );
        let err = classify_into(&rows, 0, &mut [0; 2], OnInvalid::Raise, &NEVER).unwrap_err();
        assert!(err.to_string().contains("row 1 is invalid"), "{err}");
        let mut out = [0; 2];
        classify_into(&rows, 0, &mut out, OnInvalid::Flag, &NEVER).unwrap();
        assert_eq!(out[1], UNDECIDED);
        assert_ne!(out[0], UNDECIDED);
    }

    /// A 3 x 4 grid of `x1` (a row) and `x2` (a column) with the scalar `b`.
    fn grid<'a>(
        x1: &'a [f64],
        x2: &'a [f64],
        b: &'a [f64],
        rest: &'a [f64; 4],
    ) -> StridedInputs<'a> {
        StridedInputs {
            shape: vec![3, 4],
            columns: [
                Strided::new(x1, vec![0, 1]),
                Strided::new(x2, vec![1, 0]),
                Strided::scalar(b, 2),
                Strided::scalar(&rest[0..1], 2),
                Strided::scalar(&rest[1..2], 2),
                Strided::scalar(&rest[2..3], 2),
                Strided::scalar(&rest[3..4], 2),
            ],
        }
    }

    #[test]
    fn a_non_finite_value_is_refused_at_the_first_flat_sample_reading_it() {
        let rest = [5.0, 1.0, 0.0, 0.0]; // alpha, beta, d, target
        let (x1, x2, b) = ([0.0, 0.5, 1.0, 1.5], [0.0, 0.5, 1.0], [2.0]);
        let rule = |e: CoreError| match e {
            CoreError::InvalidInput { name, rule } | CoreError::InvalidParameter { name, rule } => {
                format!("{name}: {rule}")
            }
            other => panic!("{other}"),
        };
        assert!(grid(&x1, &x2, &b, &rest).validate().is_ok());
        let bad_x1 = [0.0, 0.5, f64::NAN, 1.5];
        let e = grid(&bad_x1, &x2, &b, &rest).validate().unwrap_err();
        assert_eq!(
            rule(e),
            "x1: must be finite: non-finite value at flat index 2"
        );
        // Row 1 of x2 is first read by sample (1, 0), flat index 4.
        let bad_x2 = [0.0, f64::INFINITY, 1.0];
        let e = grid(&x1, &bad_x2, &b, &rest).validate().unwrap_err();
        assert_eq!(
            rule(e),
            "x2: must be finite: non-finite value at flat index 4"
        );
        // The inputs are checked in order: x2 before b.
        let e = grid(&x1, &bad_x2, &[f64::NAN], &rest)
            .validate()
            .unwrap_err();
        assert!(matches!(e, CoreError::InvalidInput { name: "x2", .. }));
        let e = grid(&x1, &x2, &[f64::NAN], &rest).validate().unwrap_err();
        assert!(matches!(e, CoreError::InvalidParameter { name: "b", .. }));
    }
}
