//! The viscous plant discretised under a zero-order-hold input, with its derivatives with
//! respect to the parameters: the model an identification fits to a log of the sampled loop.
//!
//! The plant `x1' = x2`, `x2' = -b x2 + a_k` with `a_k = alpha s_k + d` held on
//! `[k h, (k + 1) h)` (`s_k` the applied torque fraction) is, exactly,
//!
//! ```text
//! phi = exp(-b h),  c = (1 - phi) / b,  g = (h - c) / b
//! x2_{k+1} = phi x2_k + c a_k
//! x1_{k+1} = x1_k + c x2_k + g a_k
//! ```
//!
//! (the held-input closed form of [`crate::digital::plant`] over one period, as matrices).
//! Differentiating it gives the derivatives with respect to `theta = (b, alpha, d, x1_0,
//! x2_0)` through the same recursions, driven by
//!
//! ```text
//! phi_b = -h phi,  c_b = (h phi - c) / b,  g_b = -(c_b + g) / b
//! dx2_{k+1} = phi dx2_k + [phi_b x2_k + c_b a_k, c s_k, c, 0]          (b, alpha, d, x2_0)
//! dx1_{k+1} = dx1_k + c dx2_k + [c_b x2_k + g_b a_k, g s_k, g, 0]
//! ```
//!
//! from `dx2_0 = (0, 0, 0, 1)`, `dx1_0 = 0` (and `d x1 / d x1_0 = 1` throughout). Positions
//! are accumulated as `x1_k = x1_0 + sum_{j < k} (c x2_j + g a_j)`.

use crate::error::{CoreError, finite_input, finite_param};

/// The states of [`held_response`] and their derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldResponse {
    /// `(x1, x2)` at `t_k = k h`, `x[0] = x0`.
    pub x: Vec<[f64; 2]>,
    /// `d x_k[i] / d theta_j` with `theta = (b, alpha, d, x1_0, x2_0)`: `dx[k][i][j]`.
    pub dx: Vec<[[f64; 5]; 2]>,
}

/// The plant under the held fractions `s` (`s[k]` on `[k h, (k + 1) h)`; the last one is not
/// used: the states are those at the `s.len()` instants `k h`), exactly, with the derivatives
/// of the module docs.
///
/// # Errors
/// `b` not finite and > 0, `alpha`, `d`, `x0` or `s` not finite, `period` not finite and > 0,
/// or no sample (each named).
pub fn held_response(
    b: f64,
    alpha: f64,
    d: f64,
    x0: [f64; 2],
    s: &[f64],
    period: f64,
) -> Result<HeldResponse, CoreError> {
    let b = finite_param("b", b)?;
    if b <= 0.0 {
        return Err(CoreError::param("b", format!("must be > 0, got {b}")));
    }
    let alpha = finite_param("alpha", alpha)?;
    let d = finite_param("d", d)?;
    finite_input("x0", x0[0])?;
    finite_input("x0", x0[1])?;
    let h = finite_input("period", period)?;
    if h <= 0.0 {
        return Err(CoreError::input(
            "period",
            format!("the sample period must be > 0, got {h}"),
        ));
    }
    if s.is_empty() {
        return Err(CoreError::input("s", "needs at least one sample"));
    }
    if let Some(k) = s.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::input(
            "s",
            format!("must be finite, got {} at {k}", s[k]),
        ));
    }
    let bh = b * h;
    let phi = (-bh).exp();
    let c = -(-bh).exp_m1() / b; // 1 - phi, accurate for small b h
    let g = (h - c) / b;
    let phi_b = -h * phi;
    let c_b = (h * phi - c) / b;
    let g_b = -(c_b + g) / b;

    let n = s.len();
    let mut x = Vec::with_capacity(n);
    let mut dx = Vec::with_capacity(n);
    let (mut x2, mut sum1) = (x0[1], 0.0);
    // Derivatives of x2 and of x1 - x1_0 with respect to (b, alpha, d, x2_0).
    let (mut d2, mut d1) = ([0.0, 0.0, 0.0, 1.0], [0.0; 4]);
    let push = |x: &mut Vec<[f64; 2]>, dx: &mut Vec<[[f64; 5]; 2]>, x1, x2, d1: &[f64; 4], d2| {
        let [b2, a2, dd2, v2]: [f64; 4] = d2;
        x.push([x1, x2]);
        dx.push([[d1[0], d1[1], d1[2], 1.0, d1[3]], [b2, a2, dd2, 0.0, v2]]);
    };
    push(&mut x, &mut dx, x0[0], x2, &d1, d2);
    for (k, &sk) in s[..n - 1].iter().enumerate() {
        let a = alpha * sk + d;
        let inc = c * x2 + g * a;
        sum1 = if k == 0 { inc } else { sum1 + inc };
        let f2 = [phi_b * x2 + c_b * a, c * sk, c, 0.0];
        let f1 = [c_b * x2 + g_b * a, g * sk, g, 0.0];
        for j in 0..4 {
            let step = c * d2[j] + f1[j];
            d1[j] = if k == 0 { step } else { d1[j] + step };
        }
        for j in 0..4 {
            d2[j] = phi * d2[j] + f2[j];
        }
        x2 = phi * x2 + c * a;
        push(&mut x, &mut dx, x0[0] + sum1, x2, &d1, d2);
    }
    Ok(HeldResponse { x, dx })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::digital::plant::Plant;
    use nalgebra::Vector2;

    #[test]
    fn the_discretisation_is_the_held_input_closed_form() {
        let (b, alpha, d, h) = (2.427, 4.854, 0.3, 0.00442);
        let s: Vec<f64> = (0..200).map(|k| [1.0, -1.0, 0.0][k % 3]).collect();
        let r = held_response(b, alpha, d, [0.5, 1.5], &s, h).unwrap();
        let plant = Plant::new(b, d, 0.0).unwrap();
        let mut x = Vector2::new(0.5, 1.5);
        for (got, sk) in r.x.iter().zip(&s) {
            assert!((got[0] - x[0]).abs() < 1e-13 && (got[1] - x[1]).abs() < 1e-13);
            x = plant.advance(x, alpha * sk, h, |_| {});
        }
    }

    #[test]
    fn the_derivatives_match_central_differences() {
        let s: Vec<f64> = (0..300).map(|k| [1.0, 0.0, -1.0, 1.0][k % 4]).collect();
        let p = [2.427, 4.854, 0.3, 0.5, 1.5];
        let run = |q: [f64; 5]| held_response(q[0], q[1], q[2], [q[3], q[4]], &s, 0.01).unwrap();
        let r = run(p);
        for j in 0..5 {
            let e = 1e-6 * p[j].abs().max(1.0);
            let (mut up, mut down) = (p, p);
            up[j] += e;
            down[j] -= e;
            let (u, w) = (run(up), run(down));
            for k in 0..s.len() {
                for i in 0..2 {
                    let fd = (u.x[k][i] - w.x[k][i]) / (2.0 * e);
                    let got = r.dx[k][i][j];
                    assert!((got - fd).abs() <= 1e-6 * fd.abs() + 1e-8, "{k} {i} {j}");
                }
            }
        }
    }

    #[test]
    fn bad_arguments_are_named() {
        let e = |b, h, s: &[f64]| {
            held_response(b, 1.0, 0.0, [0.0, 0.0], s, h)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            e(0.0, 0.1, &[0.0]),
            "invalid parameter b: must be > 0, got 0"
        );
        assert!(e(1.0, -0.1, &[0.0]).starts_with("invalid input period"));
        assert!(e(1.0, 0.1, &[]).starts_with("invalid input s"));
        assert!(e(1.0, 0.1, &[f64::NAN]).contains("s: must be finite"));
    }
}
