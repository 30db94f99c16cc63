//! Shared inputs of the benchmarks (`cargo bench -p smc_benches`) and of the side-by-side
//! scripts in `benches/`: the torsional plant of SPEC §5 and a deterministic grid of starts.

use smc_core::Axis;
use smc_core::batch::{BatchInputs, Column};

/// The ECP 220 torsional plant of the paper's Example 9 (SPEC §5).
///
/// # Panics
/// Never: the parameters satisfy Theorem 5.
pub fn torsional() -> Axis {
    Axis::from_physical(0.0206, 0.05, 0.1, 1.0, 0.0).expect("valid torsional parameters")
}

/// `n x n` grid of cell centres of `[-3, 3]^2`, flattened row-major with `x1` fastest:
/// the same points as `benches/bench_batch.py` builds with numpy.
pub fn grid(n: usize) -> (Vec<f64>, Vec<f64>) {
    let coord = |i: usize| (i as f64 + 0.5) / n as f64 * 6.0 - 3.0;
    let mut x1 = Vec::with_capacity(n * n);
    let mut x2 = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            x1.push(coord(i));
            x2.push(coord(j));
        }
    }
    (x1, x2)
}

/// Batch inputs of the starts `(x1, x2)` on `axis`, target 0.
pub fn inputs<'a>(axis: &Axis, x1: &'a [f64], x2: &'a [f64]) -> BatchInputs<'a> {
    BatchInputs {
        x1: Column::Values(x1),
        x2: Column::Values(x2),
        b: Column::Scalar(axis.b()),
        alpha: Column::Scalar(axis.alpha()),
        beta: Column::Scalar(axis.beta()),
        d: Column::Scalar(axis.d()),
        target: Column::Scalar(0.0),
    }
}
