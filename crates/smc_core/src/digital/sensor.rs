//! The position measurement at the sampling instants: encoder quantization plus optional
//! Gaussian noise, `y_k = q round(x1(t_k)/q) + n_k`, `q = 2 pi / counts_per_rev`.
//!
//! The encoder is modelled as centred (`round`, the quantization error lies in `[-q/2, q/2]`,
//! zero mean); an incremental encoder that truncates only adds the constant offset `-q/2`,
//! which a homing step removes. The noise `n_k ~ N(0, noise_std²)` is drawn with
//! [`rand_distr::StandardNormal`] (ziggurat) from a `Xoshiro256PlusPlus` stream seeded with
//! the run's own seed, so a run is a deterministic function of its seed alone: it does not
//! depend on which thread, chunk or worker runs it.

use crate::error::{CoreError, finite_input};
use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::SeedableRng;
use std::f64::consts::TAU;

/// A deterministic stream of standard normal numbers `z_k ~ N(0, 1)`: [`StandardNormal`]
/// sampled from `Xoshiro256PlusPlus::seed_from_u64(seed)`.
#[derive(Debug, Clone)]
pub struct Gaussian {
    rng: Xoshiro256PlusPlus,
}

impl Gaussian {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    /// Next standard normal number.
    pub fn sample(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}

/// The encoder and the noise of one run.
#[derive(Debug, Clone)]
pub struct Sensor {
    /// Quantization step `q` (0: no quantization).
    q: f64,
    noise_std: f64,
    noise: Gaussian,
}

impl Sensor {
    /// Sensor with `counts_per_rev` counts per revolution (`None`: ideal) and noise.
    ///
    /// # Errors
    /// `counts_per_rev < 1`, `noise_std` not finite or negative.
    pub fn new(counts_per_rev: Option<u64>, noise_std: f64, seed: u64) -> Result<Self, CoreError> {
        let q = match counts_per_rev {
            None => 0.0,
            Some(0) => {
                return Err(CoreError::input(
                    "counts_per_rev",
                    "must be >= 1 (or None for an unquantized measurement)",
                ));
            }
            Some(n) => TAU / n as f64,
        };
        let noise_std = finite_input("noise_std", noise_std)?;
        if noise_std < 0.0 {
            return Err(CoreError::input(
                "noise_std",
                format!("must be >= 0, got {noise_std}"),
            ));
        }
        Ok(Self {
            q,
            noise_std,
            noise: Gaussian::new(seed),
        })
    }

    /// Quantization step `q = 2 pi / counts` (0 for an ideal encoder).
    pub fn step(&self) -> f64 {
        self.q
    }

    /// `q round(x1/q)` (identity without quantization).
    pub fn quantize(&self, x1: f64) -> f64 {
        if self.q == 0.0 {
            x1
        } else {
            self.q * (x1 / self.q).round()
        }
    }

    /// The next measurement `y_k` of the position `x1(t_k)`.
    pub fn measure(&mut self, x1: f64) -> f64 {
        let y = self.quantize(x1);
        if self.noise_std == 0.0 {
            y
        } else {
            y + self.noise_std * self.noise.sample()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_stream_is_deterministic_and_standard() {
        let mut g = Gaussian::new(7);
        let v: Vec<f64> = (0..200_000).map(|_| g.sample()).collect();
        let mut h = Gaussian::new(7);
        assert!(v.iter().take(100).all(|&z| z == h.sample()));
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / n;
        // Standard errors: 1/sqrt(n) = 2.2e-3 for the mean, sqrt(2/n) = 3.2e-3 for the variance.
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "var {var}");
        assert_ne!(Gaussian::new(8).sample(), Gaussian::new(7).sample());
    }

    #[test]
    fn quantization_rounds_to_the_nearest_count() {
        let s = Sensor::new(Some(16_000), 0.0, 0).unwrap();
        let q = TAU / 16_000.0;
        assert_eq!(s.quantize(0.4 * q), 0.0);
        assert_eq!(s.quantize(0.6 * q), q);
        assert_eq!(s.quantize(-2.6 * q), -3.0 * q);
        assert!(Sensor::new(Some(0), 0.0, 0).is_err());
        assert!(
            Sensor::new(None, -1.0, 0)
                .unwrap_err()
                .to_string()
                .contains("noise_std")
        );
    }
}
