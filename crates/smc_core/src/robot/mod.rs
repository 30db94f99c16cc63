//! n-DOF mechanical systems under the decoupling control of SPEC §1 with the cruise-speed
//! sliding-mode law on every axis, and a general event-driven integrator for the cases where
//! the closed loop is not piecewise linear (coupling, model mismatch, disturbances `d(t)`).
//!
//! Modules, one concept each: [`model`] (the `Model` trait, the Cartesian robot of eq. (31),
//! a two-link arm with dialable coupling, the torsional plant), [`control`] (the decoupling
//! law from a nominal model and the affine closed loop `q'' = a + G s`), [`disturbance`]
//! (external forces `d(t)`), [`dop853`] and [`dop853_coefficients`] (the Runge-Kutta pair with
//! dense output), [`integrator`] (events, Filippov sliding on any subset of axes, statuses),
//! [`run`] (a finished run as columns and back, validated; its worst-case memory, checked
//! against the budget before a run starts), [`mismatch`] (Example 8's constants, the exact
//! equivalent axes of a mismatched nominal model and Theorem 5 for them).
//!
//! # Model mismatch on the Cartesian robot (exact mapping)
//!
//! True effective masses `mu = (m1 + m2 + m3, m2 + m3, m3)`, nominal `mu^`, true gravity force
//! on axis 3 `m3 g`, nominal `m3^ g^`, `C = C^ = 0`, no friction, a constant target and an
//! external force `d_ext`. The decoupling law gives `tau_i = mu^_i (u_i - b_i q_i') + gh_i`
//! with `gh = (0, 0, m3^ g^)`, and the plant `mu_i q_i'' + g_i = tau_i + d_ext_i` with
//! `g = (0, 0, m3 g)`. With `rho_i = mu_i / mu^_i` and `u_i = -alpha_i s_i`:
//!
//! `q_i'' = -(b_i / rho_i) q_i' - (alpha_i / rho_i) s_i + (gh_i - g_i + d_ext_i) / mu_i`,
//!
//! exactly an axis of SPEC §1 with parameters `(b/rho, alpha/rho, beta, d)`,
//! `d_i = (gh_i - g_i + d_ext_i)/mu_i`; in particular `d_3 = (m3^ g^ - m3 g)/m3` (m3 the true
//! mass) and `d_1 = d_2 = 0` without external force. The sliding lines survive iff
//! `alpha_i/rho_i > (b_i/rho_i) beta_i + |d_i|` (Theorem 5 for the mapped axis), i.e.
//! `alpha_i - b_i beta_i > rho_i |d_i|`. One function computes the mapping,
//! [`mismatch::equivalent_axes`], and one the rule, [`mismatch::theorem5_violations`]. The mapping
//! is exact only for regulation: with a tracking reference the feedforward `b xd' + xd''` is
//! also scaled by `1/rho`, which leaves a residual time-varying disturbance.
//!
//! # Weak coupling (the two-link arm)
//!
//! `TwoLinkArm` with coupling scale `eps` as the true plant and its decoupled `eps = 0` version
//! as the nominal model: the off-diagonal entries of `G = M^-1 M^ diag(-alpha)` grow with
//! `eps` and the sliding axes see the other axis's relay as a disturbance. Measured (targets
//! (1, -0.8) from rest, b = 2, alpha = 3, beta = 0.5 per joint, t in [0, 6], eps in steps of
//! 0.025): one uninterrupted cruise per joint and convergence up to `eps = 0.225`; an extra
//! slide (an overshoot, still converging) from 0.25; the equivalent control leaving [-1, 1]
//! mid-cruise (`slide_exit`) from 0.55, still converging up to 1; at `eps = 1` (the textbook
//! arm) joint 1's oscillation around its target collapses in finite time at t = 2.735 s (a
//! Zeno accumulation of alternating switches of both joints) and the `rest_start` rule puts it
//! at rest (without the rule the run stops on `max_events`). Tests: `tests/robot.rs`
//! (`two_link_arm_*`).
//!
//! # Limits
//!
//! Sliding is entered one axis at a time (the Filippov test of axis i holds the other axes'
//! relays, with the sliding and resting axes on their equivalent controls); a sliding motion
//! that exists only jointly on the intersection of two switching lines is not detected and
//! shows up as a Zeno run of switches, stopped by `max_events`. The `rest_start` rule (an axis
//! crossing at `|e2| <= rest_fraction * beta`, default `1e-9`) is the one place with a
//! threshold; the decoupled oscillation never gets near it within any realistic event budget.

pub mod control;
pub mod disturbance;
pub mod dof;
pub mod dop853;
pub mod dop853_coefficients;
pub mod integrator;
pub mod mismatch;
pub mod model;
pub mod run;

pub use control::{Affine, AxisReference, ClosedLoop, EquivalentWork, FieldWork};
pub use disturbance::{Disturbance, PerAxis, Profile};
pub use integrator::{
    DEFAULT_REST_FRACTION, Event as RobotEvent, Events as RobotEvents, Kind,
    Options as RobotOptions, Run, Sample, simulate,
};
pub use mismatch::{
    CARTESIAN_AXIS_NAMES, EXAMPLE8_ALPHA, EXAMPLE8_B, EXAMPLE8_BETA, EXAMPLE8_MASSES,
    EXAMPLE8_T_END, EXAMPLE8_TARGETS, EquivalentAxis, Theorem5Violation, equivalent_axes,
    example8_axes, example8_robot, theorem5_violations,
};
pub use model::{
    Builtin, CartesianRobot, Model, Torsional, TwoLinkArm, check_inertia, check_inertia_into,
    cholesky_solve, same_model,
};
pub use run::{Columns, ROBOT_MODES, Table, check_memory, event_bytes, sample_bytes};
