//! SPEC §4: the basin of every initial condition by exact simulation equals the analytic label
//! of the gamma formulas, except within a relative 1e-9 of a boundary curve.

use nalgebra::Vector2;
use smc_core::batch::classify;
use smc_core::{Axis, Basin};

/// xorshift64*: a deterministic stream for the test (no dependency needed).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// Whether the analytic label changes within a relative `1e-9` box around `x`.
fn near_boundary(axis: &Axis, x: Vector2<f64>) -> bool {
    let l = Basin::analytic(axis, x);
    let h = 1e-9 * x.norm().max(axis.beta());
    [
        (-h, 0.0),
        (h, 0.0),
        (0.0, -h),
        (0.0, h),
        (h, h),
        (-h, -h),
        (h, -h),
        (-h, h),
    ]
    .iter()
    .any(|&(a, b)| Basin::analytic(axis, x + Vector2::new(a, b)) != l)
}

#[test]
fn simulated_labels_equal_analytic_labels() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut counts = [0usize; 3];
    let mut excluded = 0;
    for set in 0..40 {
        let b = rng.uniform(0.1, 5.0);
        let beta = rng.uniform(0.2, 3.0);
        let d = if set % 2 == 0 {
            0.0
        } else {
            rng.uniform(-0.8, 0.8) * b * beta
        };
        let alpha = (b * beta + d.abs()) * rng.uniform(1.01, 4.0);
        let axis = Axis::new(b, alpha, beta, d).unwrap();
        let span = 3.0 * beta;
        for _ in 0..5000 {
            let x = Vector2::new(
                rng.uniform(-2.0 * span, 2.0 * span),
                rng.uniform(-span, span),
            );
            let sim = classify(axis, x);
            let ana = Basin::analytic(&axis, x) as u8;
            if sim != ana {
                assert!(
                    near_boundary(&axis, x),
                    "mismatch away from a boundary: {axis:?} x = {x:?}: sim {sim} vs analytic {ana}"
                );
                excluded += 1;
            }
            counts[usize::from(ana)] += 1;
        }
    }
    // Every basin is well represented and the boundary band is thin.
    assert!(counts.iter().all(|&c| c > 2_000), "{counts:?}");
    assert!(excluded < 10, "{excluded} points within 1e-9 of a boundary");
}

#[test]
fn labels_on_the_special_sets() {
    let axis = Axis::new(1.3, 1.0, 0.5, 0.0).unwrap();
    for (x, want) in [
        ((0.0, 0.0), Basin::T),
        ((0.0, 0.5), Basin::T),
        ((0.0, -0.5), Basin::T),
        ((0.7, -0.5), Basin::GammaR),
        ((-0.7, 0.5), Basin::GammaL),
        ((5.0, 3.0), Basin::GammaR),
        ((-5.0, -3.0), Basin::GammaL),
    ] {
        let x = Vector2::new(x.0, x.1);
        assert_eq!(classify(axis, x), want as u8, "{x:?}");
        assert_eq!(Basin::analytic(&axis, x), want, "{x:?}");
    }
}
