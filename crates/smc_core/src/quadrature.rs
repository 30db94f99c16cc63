//! Gauss–Legendre quadrature with an a-priori error bound for analytic integrands.
//!
//! The rule has [`NODES`] nodes. Its error on `[m - h, m + h]` is bounded through the Bernstein
//! ellipse `E_rho` of the interval (foci `m -+ h`, semi-axes `h (rho + 1/rho)/2` along the
//! real axis and `h (rho - 1/rho)/2` across it; [`ellipse`]): if `f` is analytic inside
//! `E_rho` and `|f| <= M` there, the Chebyshev coefficients of `f` (mapped to `[-1, 1]`) obey
//! `|a_k| <= 2 M rho^-k`, so the polynomial of degree `2 NODES - 1` made of its first terms
//! is within `2 M rho^(1 - 2 NODES)/(rho - 1)` of `f` on the interval. The rule integrates
//! that polynomial exactly and its positive weights sum to 2, so
//!
//! `|integral - rule| <= h * 4 * 2 M rho^(1 - 2 NODES)/(rho - 1) = h * M * ERROR_FACTOR`
//!
//! (Trefethen, *Approximation Theory and Approximation Practice*, Theorems 8.1, 8.2 and
//! 19.3 give the same argument). With `rho = 2` and 32 nodes the factor is `8.7e-19`.

use std::sync::OnceLock;

/// Nodes of the rule.
pub const NODES: usize = 32;

/// `rho` of the Bernstein ellipse the error bound uses.
pub const RHO: f64 = 2.0;

/// `8 rho^(1 - 2 NODES)/(rho - 1)`: the error is at most `h * M * ERROR_FACTOR` (module
/// documentation).
pub const ERROR_FACTOR: f64 = 8.0 / (RHO - 1.0) / 9_223_372_036_854_775_808.0; // 2^63 = rho^(2 NODES - 1)

/// Semi-axes `(along, across)` of the Bernstein ellipse `E_RHO` of an interval of half-length
/// `h`: `h (rho + 1/rho)/2` and `h (rho - 1/rho)/2`.
pub fn ellipse(h: f64) -> (f64, f64) {
    (h * 0.5 * (RHO + 1.0 / RHO), h * 0.5 * (RHO - 1.0 / RHO))
}

/// Nodes in `(-1, 1)` (increasing) and weights of the rule, computed once by Newton's method
/// on the Legendre polynomial (three-term recurrence), to a few ulps.
pub fn rule() -> &'static [(f64, f64); NODES] {
    static RULE: OnceLock<[(f64, f64); NODES]> = OnceLock::new();
    RULE.get_or_init(|| {
        let n = NODES as f64;
        let mut out = [(0.0, 0.0); NODES];
        for (i, slot) in out.iter_mut().enumerate() {
            // Root i+1 counted from +1, mirrored below into increasing order.
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (p, d) = legendre(x);
                dp = d;
                let dx = p / d;
                x -= dx;
                if dx.abs() <= 1e-17 {
                    break;
                }
            }
            let (_, d) = legendre(x);
            if d.is_finite() {
                dp = d;
            }
            *slot = (-x, 2.0 / ((1.0 - x * x) * dp * dp));
        }
        out
    })
}

/// `(P_n(x), P_n'(x))` for `n = NODES`.
fn legendre(x: f64) -> (f64, f64) {
    let (mut p0, mut p1) = (1.0, x);
    for k in 2..=NODES {
        let k = k as f64;
        let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
    }
    let n = NODES as f64;
    (p1, n * (x * p1 - p0) / (x * x - 1.0))
}

/// The rule applied to `f` on `[m - h, m + h]`.
pub fn integrate(m: f64, h: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let sum: f64 = rule().iter().map(|&(x, w)| w * f(m + h * x)).sum();
    h * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rule_is_exact_to_degree_63() {
        let r = rule();
        assert!((r.iter().map(|&(_, w)| w).sum::<f64>() - 2.0).abs() < 1e-14);
        for w in r.windows(2) {
            assert!(w[0].0 < w[1].0, "nodes increase");
        }
        for k in 0..64 {
            let got = integrate(0.0, 1.0, |x| x.powi(k));
            let exact = if k % 2 == 1 {
                0.0
            } else {
                2.0 / f64::from(k + 1)
            };
            assert!((got - exact).abs() < 1e-14, "x^{k}: {got} vs {exact}");
        }
        // P_32² (degree 64, integral 2/65) vanishes at every node: the nodes are its roots.
        assert!(integrate(0.0, 1.0, |x| legendre(x).0.powi(2)).abs() < 1e-25);
    }

    #[test]
    fn the_error_stays_within_the_bound() {
        // f = 1/(x - p), pole at p outside the ellipse E_2 of [m - h, m + h]: on the ellipse
        // |f| <= 1/(p - m - along).
        assert!((ERROR_FACTOR - 8.0 * 2f64.powi(-63)).abs() < 1e-30);
        for &(m, h, p) in &[
            (0.0, 1.0, 1.3),
            (0.0, 1.0, 1.26),
            (5.0, 0.1, 5.13),
            (0.0, 1.0, 3.0),
        ] {
            let (along, _) = ellipse(h);
            assert!(p - m > along);
            let exact = ((p - m - h) / (p - m + h)).abs().ln();
            let got = integrate(m, h, |x| 1.0 / (x - p));
            // The bound, and the rounding of 32 terms of at most |f| <= 1/(p - m - h).
            let rounding = 64.0 * f64::EPSILON * h / (p - m - h);
            let bound = h * ERROR_FACTOR / (p - m - along) + rounding;
            assert!(
                (got - exact).abs() <= bound,
                "{m} {h} {p}: {} > {bound}",
                got - exact
            );
        }
        // A pole inside the ellipse: the error is far larger than the bound would say.
        let got = integrate(0.0, 1.0, |x| 1.0 / (x - 1.01));
        assert!((got - (0.01f64 / 2.01).ln()).abs() > 1e-6);
    }
}
