//! The digital implementation: the controller runs at sampling instants
//! `t_k = k h` on a measured angle and an estimated speed, its output is held (zero-order
//! hold), and the plant is propagated exactly between samples.
//!
//! Within a period the input is constant, so the plant is linear with constant input in each
//! contact mode and every piece is a closed form ([`plant`]). Mode changes are located
//! exactly: the velocity reaching zero under Coulomb friction has a closed-form instant, a
//! backlash impact is bisected to machine precision on a monotone bracket of the closed-form
//! gap ([`backlash`]). The continuous
//! observer is integrated with the plant by the exponential of the augmented matrix
//! ([`observer`]). There is no integration error: a run is exact up to rounding.
//!
//! Modules: [`plant`] (axis + Coulomb friction with sticking, exact held-input propagation),
//! [`backlash`] (motor and load behind a dead zone, rigid inelastic contact),
//! [`sensor`] (encoder quantization and seeded noise), [`observer`] (the Example 10 observer,
//! continuous and ZOH-discretized, finite difference, ideal), [`sampled`] (the loop),
//! [`metrics`] (chattering and accuracy metrics), [`batch`] (many runs in parallel), [`store`]
//! (a run as bytes and back, validated).
//!
//! # How the ultimate bounds scale with the period `h`
//!
//! In the final phase `|x2| < beta`, so `sign(sigma) = sign(x1(t_k))`: a sampled relay on
//! position, damped only by viscosity. `V = x2²/2 + alpha |x1|` has `V' = -b x2²` while
//! `u = -alpha sign(x1)`. A crossing of `x1 = 0` at speed `v` is seen up to one period late:
//! during the delay `delta in [0, h)` the control still pushes forward and
//! `V' = -b x2² + 2 alpha |x2|`, so the late switch injects about `2 alpha v delta`, on
//! average `alpha v h` (`delta` uniform). Viscosity removes per half cycle (duration about
//! `2v/alpha`, `x2` going from `v` to `-v` at rate about `alpha`)
//! `b int x2² dt = 2 b v³ / (3 alpha)`. The balance gives
//!
//! ```text
//! v² = 3 alpha² h / (2 b),   velocity bound ~ alpha sqrt(3 h / (2 b))   ∝ h^(1/2)
//! position bound ~ v² / (2 alpha) = 3 alpha h / (4 b)                   ∝ h^1
//! ```
//!
//! (not the `h²`/`h` of second-order sliding), valid while `sqrt(3 b h / 2) << 1` and
//! `v < beta`. The test `sampled_bounds_scale_as_predicted` fits both exponents and checks
//! the prefactors; `docs/theory/sampled_scaling.md` has the derivation and the measurements.
//!

pub mod backlash;
pub mod batch;
pub mod metrics;
pub mod observer;
pub mod plant;
pub mod sampled;
pub mod sensor;
pub mod store;

pub use backlash::{Backlash, Measured};
pub use metrics::{MetricOptions, Metrics};
pub use observer::ObserverKind;
pub use plant::Plant;
pub use sampled::{Config, DigitalRun, SampledReference, Table, simulate};
