//! The ECP Model 220 industrial emulator of the paper's Examples 9-11 (SPEC §5): the torsional
//! plant and the digital setup of its experiment. One place for these numbers: the digital
//! defaults ([`crate::digital::config`]), the Python package (exported through the binding)
//! and the benchmarks take them from here.
//!
//! ```
//! use smc_core::ecp;
//! let axis = ecp::torsional();
//! assert_eq!(axis.b(), ecp::DAMPING / ecp::INERTIA); // 2.427 1/s
//! assert_eq!(axis.alpha(), ecp::TORQUE / ecp::INERTIA); // 4.854 rad/s²
//! assert_eq!(axis.beta(), ecp::CRUISE_SPEED);
//! ```

use crate::axis::Axis;

/// Inertia `J` of the torsional plant, kg m² (Example 9, SPEC §5).
pub const INERTIA: f64 = 0.0206;

/// Viscous damping `b^` of the torsional plant, N m s/rad (Example 9, SPEC §5); in axis units
/// `b = b^/J = 2.427` 1/s.
pub const DAMPING: f64 = 0.05;

/// Control torque magnitude `alpha` of Example 9, N m (SPEC §5); in axis units
/// `alpha/J = 4.854` rad/s².
pub const TORQUE: f64 = 0.1;

/// Cruise speed `beta` of Example 9, rad/s (SPEC §5).
pub const CRUISE_SPEED: f64 = 1.0;

/// Controller sample period of the ECP 220 digital setup, s (SPEC §5, Example 10).
pub const PERIOD: f64 = 4.42e-3;

/// Encoder resolution of the ECP 220, counts per revolution (SPEC §5, Example 10): a
/// quantization step `q = 2 pi / 16000 = 3.93e-4` rad.
pub const COUNTS_PER_REV: u64 = 16_000;

/// Example 10's observer gain `K = (k1, k2)`, 1/s and 1/s² (SPEC §5): the poles of `A - K C`
/// are about -49.9 and -75.1 1/s for the torsional `b`.
pub const OBSERVER_GAIN: [f64; 2] = [122.57, 3450.0];

/// The torsional axis of Examples 9-11 in axis units (`b = b^/J`, `alpha = torque/J`,
/// `beta` = the cruise speed, no disturbance), through [`Axis::from_physical`].
///
/// # Panics
/// Never: the constants satisfy Theorem 5 (`0.1 > 0.05 * 1`), which the tests check.
pub fn torsional() -> Axis {
    Axis::from_physical(INERTIA, DAMPING, TORQUE, CRUISE_SPEED, 0.0)
        .expect("the ECP 220 constants satisfy Theorem 5")
}
