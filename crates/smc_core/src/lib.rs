//! # `smc_core`
//!
//! Exact, event-driven simulation of one axis `x1' = x2`, `x2' = -b x2 + u + d` under the
//! cruise-speed sliding-mode controller `u = -alpha sign(beta sgn(x1 - xd) + x2)`.
//!
//! Between switches the closed loop is linear with constant input, so each segment has a
//! closed form ([`segment`]) and each event time is the root of a known transcendental
//! equation ([`roots`]); the mode machine ([`engine`]) chains them with the Filippov
//! conventions of the project's SPEC §2. There is no step size and no tolerance.
//!
//! Modules, one concept each: [`axis`] (parameters, validation, gamma and V), [`mode`]
//! (modes, event kinds, events), [`segment`] (closed forms), [`roots`] (event times),
//! [`engine`] (the mode machine and stopping rules), [`outcome`] (the outcomes of a run,
//! one rule for single runs and batches), [`trajectory`] (a run and its dense
//! evaluation), [`tracking`] (references for Corollary 7), [`basin`] (the basins of
//! attraction, analytically), [`basin_probability`] (the probability of each basin for a
//! random start, by closed forms and bounded quadrature), [`lambert`] (the two real branches
//! of Lambert W, in logarithmic form), [`quadrature`] (Gauss–Legendre with an a-priori error
//! bound), [`margin`] (distances to the basin boundaries, in the state and
//! in the parameters), [`interval`] (interval arithmetic for their guaranteed zero
//! isolation), [`batch`] (many runs in parallel, outcomes only), [`strided`] (basin labels of
//! inputs broadcast by strides), [`cancel`] (cooperative cancellation),
//! [`memory`] (the memory budget), [`sensitivity`] (exact derivatives of events and outcomes
//! with respect to the initial state and the parameters), [`error`],
//! [`robot`] (n-DOF mechanisms, decoupling control, the general event-driven integrator),
//! [`digital`] (the sampled-data implementation: ZOH, quantization, observer, Coulomb
//! friction, backlash).

pub mod axis;
pub mod basin;
pub mod basin_probability;
pub mod batch;
pub mod cancel;
pub mod digital;
pub mod ecp;
pub mod engine;
pub mod error;
pub mod interval;
pub mod lambert;
pub mod margin;
pub mod memory;
pub mod mode;
pub mod outcome;
pub mod quadrature;
pub mod return_map;
mod return_map_table;
pub mod robot;
pub mod roots;
pub mod segment;
pub mod sensitivity;
pub mod strided;
pub mod tracking;
pub mod trajectory;

pub use axis::Axis;
pub use basin::Basin;
pub use batch::{BatchInputs, Column, OnInvalid, OutputSlices, RunOptions};
pub use engine::{DEFAULT_MAX_EVENTS, Options, Stepper};
pub use error::CoreError;
pub use mode::{Event, EventKind, Mode};
pub use outcome::{Outcome, RunStatus};
pub use tracking::{Cosine, Reference};
pub use trajectory::Trajectory;
