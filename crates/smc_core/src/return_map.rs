//! The oscillation's return map as a table of polynomials (SPEC §3).
//!
//! From `(0, v)` on the axis inside `G`, the free segment returns to `x1 = 0` at the
//! dimensionless time `w > 0` solving
//!
//! ```text
//! eps = w/(1 - e^{-w}) - 1,      eps = -v/c  (c the segment's terminal velocity),
//! ```
//!
//! a function of `eps` alone, whatever `b`, `alpha`, `d` and the direction. Writing
//! `R(eps) = w/eps - 1`, the crossing is `w = eps (1 + R)` and, since `x1` returns to 0,
//! `x2 = v + c w = c (w - eps) = -v R`: the return velocity is the start's times `-R`, with
//! `0 < R < 1`, no exponential and no cancellation.
//!
//! Since `|v| <= beta < (alpha - |d|)/b <= |c|` (the axis' standing condition
//! `alpha > b beta + |d|`), every return of a valid axis has `eps < 1`. Below `eps = 0.1` the
//! engine sums the reversed series instead ([`crate::roots::return_crossing`]); on
//! `[1/16, 1)` `R` is tabulated (`return_map_table.rs`): on each of eight intervals per
//! octave, a degree-9 polynomial in `t = (eps - mid)/half_width` interpolating `R` at
//! Chebyshev nodes in 50-digit arithmetic, evaluated in f64 by Estrin's scheme to within 1.7
//! ulps of `R` (checked against 50-digit roots by `tools/return_map_table.py`, which writes the
//! table). One evaluation costs about twenty flops, against two to four Halley steps with an
//! exponential each.

use crate::return_map_table::RATIO;

/// Smallest `eps` of the table (`1/16`); the table ends at `eps = 1`.
const TABLE_FROM: f64 = 0.0625;

/// `R(eps) = w/eps - 1` of the return map for `eps` in `[1/16, 1)`, `None` outside (or NaN).
///
/// The interval is read off the bits of `eps`: its binade and its top three mantissa bits.
/// `t = (eps - mid) * (1/half_width)` is exact (`eps` and `mid` lie in one binade, and
/// `1/half_width` is a power of two), so the only roundings are the polynomial's.
#[inline]
#[allow(clippy::suboptimal_flops)]
pub fn ratio(eps: f64) -> Option<f64> {
    if !(TABLE_FROM..1.0).contains(&eps) {
        return None;
    }
    let row = ((eps.to_bits() >> 49) - (TABLE_FROM.to_bits() >> 49)) as usize;
    let [mid, scale, c0, c1, c2, c3, c4, c5, c6, c7, c8, c9] = RATIO[row];
    let t = (eps - mid) * scale;
    let t2 = t * t;
    let t4 = t2 * t2;
    let (p01, p23, p45, p67, p89) = (
        c0 + c1 * t,
        c2 + c3 * t,
        c4 + c5 * t,
        c6 + c7 * t,
        c8 + c9 * t,
    );
    Some((p01 + p23 * t2) + t4 * ((p45 + p67 * t2) + t4 * p89))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_cover_the_domain_in_order() {
        // Each row's interval [mid - h, mid + h) starts where the previous one ends, and the
        // row read off the bits of eps is the interval holding eps.
        let mut start = TABLE_FROM;
        for (k, row) in RATIO.iter().enumerate() {
            let half = 1.0 / row[1];
            assert_eq!(row[0] - half, start, "row {k}");
            for eps in [start, row[0], f64::from_bits((row[0] + half).to_bits() - 1)] {
                let t = (eps - row[0]) * row[1];
                assert!((-1.0..1.0).contains(&t), "row {k}, eps = {eps}: t = {t}");
                assert!(ratio(eps).is_some());
            }
            start = row[0] + half;
        }
        assert_eq!(start, 1.0);
        for eps in [
            0.0,
            0.06,
            f64::from_bits(TABLE_FROM.to_bits() - 1),
            1.0,
            2.0,
            f64::NAN,
            -0.5,
        ] {
            assert_eq!(ratio(eps), None, "eps = {eps}");
        }
    }

    #[test]
    fn ratio_solves_the_return_condition() {
        // eps = w/(1 - e^{-w}) - 1 at w = eps (1 + R), i.e. w - (1 + eps)(1 - e^{-w}) = 0, to
        // the rounding of that residual (about |w| ulps), and R decreases with eps within (0, 1).
        let mut prev = 1.0;
        for i in 0..=20_000 {
            let eps = TABLE_FROM + (1.0 - TABLE_FROM) * f64::from(i) / 20_000.5;
            let r = ratio(eps).expect("in the table");
            let w = eps * (1.0 + r);
            let residual = w - (1.0 + eps) * -(-w).exp_m1();
            // d(residual)/dw = 1 - (1 + eps) e^{-w} is about w/2 here: an error dR gives a
            // residual of about eps dR w/2.
            assert!(
                residual.abs() <= 8.0 * f64::EPSILON * w,
                "eps = {eps}: {residual:e}"
            );
            assert!(
                r > 0.0 && r < 1.0 && r <= prev + 4.0 * f64::EPSILON,
                "eps = {eps}"
            );
            prev = r;
        }
    }
}
