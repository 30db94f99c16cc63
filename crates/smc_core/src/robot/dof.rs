//! Loop bounds over the joints (or the components of the integrated state): a compile-time
//! constant for the small robots, or a run-time count.
//!
//! The closed-loop field is evaluated about fifteen times per integrator step, and for the
//! robots of the examples (1 to 3 joints) its loops over `n` cost more in counting, bounds
//! checks and branches than in arithmetic. A kernel written over [`Dof`] and called through
//! `by_dof!` is compiled once per small `n` (loops unrolled, slice lengths known) and once for
//! any `n`: the same floating-point operations in the same order, so every path gives the same
//! bits. The DOP853 steps ([`super::dop853`]) are dispatched the same way on the length of
//! the state they integrate (`by_state_len!`).

/// A number of joints `n`, known at compile time ([`Fixed`]) or at run time (`usize`).
pub trait Dof: Copy {
    /// `n`.
    fn get(self) -> usize;
}

/// `N` joints, known at compile time.
#[derive(Debug, Clone, Copy)]
pub struct Fixed<const N: usize>;

impl<const N: usize> Dof for Fixed<N> {
    #[inline]
    fn get(self) -> usize {
        N
    }
}

impl Dof for usize {
    #[inline]
    fn get(self) -> usize {
        self
    }
}

/// `by_dof!(n, |d| body)`: `body` with `d` a [`Fixed`] for `n` in `1..=4`, else `d = n`.
macro_rules! by_dof {
    ($n:expr, |$d:ident| $body:expr) => {
        match $n {
            1 => {
                let $d = $crate::robot::dof::Fixed::<1>;
                $body
            }
            2 => {
                let $d = $crate::robot::dof::Fixed::<2>;
                $body
            }
            3 => {
                let $d = $crate::robot::dof::Fixed::<3>;
                $body
            }
            4 => {
                let $d = $crate::robot::dof::Fixed::<4>;
                $body
            }
            n => {
                let $d: usize = n;
                $body
            }
        }
    };
}
pub(crate) use by_dof;

/// `by_state_shape!(stride, len, |s, d| body)`: `body` with `s` and `d` [`Fixed`] for the
/// states of `1..=4` joints (`stride = 3 n` components stored, `len = 2 n` integrated without
/// the quadratures or `3 n` with them), else `s = stride`, `d = len`.
macro_rules! by_state_shape {
    ($stride:expr, $len:expr, |$s:ident, $d:ident| $body:expr) => {
        match ($stride, $len) {
            (3, 2) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<3>,
                    $crate::robot::dof::Fixed::<2>,
                );
                $body
            }
            (3, 3) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<3>,
                    $crate::robot::dof::Fixed::<3>,
                );
                $body
            }
            (6, 4) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<6>,
                    $crate::robot::dof::Fixed::<4>,
                );
                $body
            }
            (6, 6) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<6>,
                    $crate::robot::dof::Fixed::<6>,
                );
                $body
            }
            (9, 6) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<9>,
                    $crate::robot::dof::Fixed::<6>,
                );
                $body
            }
            (9, 9) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<9>,
                    $crate::robot::dof::Fixed::<9>,
                );
                $body
            }
            (12, 8) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<12>,
                    $crate::robot::dof::Fixed::<8>,
                );
                $body
            }
            (12, 12) => {
                let ($s, $d) = (
                    $crate::robot::dof::Fixed::<12>,
                    $crate::robot::dof::Fixed::<12>,
                );
                $body
            }
            (stride, len) => {
                let ($s, $d): (usize, usize) = (stride, len);
                $body
            }
        }
    };
}
pub(crate) use by_state_shape;

#[cfg(test)]
mod tests {
    use super::*;

    fn sum_of_squares<D: Dof>(d: D, v: &[f64]) -> f64 {
        let v = &v[..d.get()];
        let mut acc = 0.0;
        for x in v {
            acc += x * x;
        }
        acc
    }

    #[test]
    fn every_dispatch_gives_the_run_time_bits() {
        let v: Vec<f64> = (0..7).map(|i| 0.1 + f64::from(i) / 3.0).collect();
        for n in 0..=7 {
            let fixed = by_dof!(n, |d| sum_of_squares(d, &v));
            assert_eq!(fixed.to_bits(), sum_of_squares(n, &v).to_bits(), "n = {n}");
        }
    }
}
