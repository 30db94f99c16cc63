//! The digital implementation: the controller runs at sampling instants
//! `t_k = k h` on a measured angle and an estimated speed, its output is held (zero-order
//! hold), and the plant is propagated exactly between samples.
//!
//! Within a period the input is constant, so the plant is linear with constant input in each
//! contact mode and every piece is a closed form ([`plant`]). Mode changes are located
//! exactly: the velocity reaching zero under Coulomb friction has a closed-form instant, a
//! backlash impact is bisected to machine precision on a monotone bracket of the closed-form
//! gap ([`backlash`]). The continuous observer is integrated with the plant by the exponential
//! of the augmented matrix ([`observer`]). There is no integration error: a run is exact up to
//! rounding.
//!
//! Modules:
//!
//! * [`config`]: what a run is configured with, checked before it runs;
//! * [`sizing`]: the samples and bytes of a run, the memory check;
//! * [`reference`](mod@reference): the target at the samples;
//! * [`plant`]: the axis with Coulomb friction and sticking, exact held-input propagation;
//! * [`backlash`]: motor and load behind a dead zone, rigid inelastic contact;
//! * [`sensor`]: encoder quantization and seeded noise;
//! * [`observer`]: the Example 10 observer (continuous and ZOH-discretized), finite
//!   difference, ideal;
//! * [`law`]: the controller (relay law, its state between samples, its replay on a log) and
//!   the ultimate bounds of the sampled relay;
//! * [`sampled`]: the loop;
//! * [`storage`]: a stored run and the exact state between its samples;
//! * [`validate`]: what a stored run must satisfy;
//! * [`metrics`]: chattering and accuracy metrics;
//! * [`batch`]: many runs in parallel;
//! * [`zoh`]: the plant discretised under the held input with its parameter derivatives (the
//!   identification model).
//!
//! In the final phase the loop is a sampled relay on position: its ultimate bounds scale as
//! `|x1 - xd| ~ 3 alpha h / (4 b)` and `|x2| ~ alpha sqrt(3 h / (2 b))`, derived in [`law`]
//! ([`law::SampledLaw`]) and measured in `docs/theory/sampled_scaling.md`.

pub mod backlash;
pub mod batch;
pub mod config;
pub mod law;
pub mod metrics;
pub mod observer;
pub mod plant;
pub mod reference;
pub mod sampled;
pub mod sensor;
pub mod sizing;
pub mod storage;
pub mod validate;
pub mod zoh;

pub use backlash::{Backlash, Measured};
pub use config::Config;
pub use law::{Law, SampledLaw};
pub use metrics::{MetricOptions, Metrics};
pub use observer::ObserverKind;
pub use plant::Plant;
pub use reference::{SampledReference, Table};
pub use sampled::{simulate, simulate_metrics};
pub use storage::DigitalRun;
