//! What a stored run must satisfy to be one the loop could have produced under its
//! configuration ([`DigitalRun::validate`]), e.g. a run rebuilt from its arrays, and the check
//! that settings restored beside a run are its own ([`DigitalRun::check_config`]).
//!
//! With `n` the samples of `[0, t_end]` ([`sample_count`]): `t_k = k h` (to `1e-9 h`), every
//! part of its length and finite, `relay` in `{-1, 0, 1}`, the position of `estimate` equal to
//! `y`, and `u` the held law of `relay` and `reference`,
//!
//! ```text
//! u_k = sat(-alpha s_j + b xd'(t_j) + xd''(t_j), u_max),   j = k  (j = k - 1 and u_0 = 0 with the delay)
//! ```
//!
//! ([`crate::digital::law::Law::held`]); a constant target only if every reference row is
//! `[target, 0, 0]`. Then the run is replayed: the loop runs again from `x[0]` with the
//! configuration (its noise seed included), the horizon and the reference rows, and every
//! stored sample (state, other body, measurement, estimate, control, relay, reference,
//! envelope) and the end state must be the replay's bit for bit, so that a run that passes
//! is exactly one the loop produces (its metrics, computed from the samples, with it).

use crate::cancel::Cancel;
use crate::digital::config::Config;
use crate::digital::law::Law;
use crate::digital::reference::SampledReference;
use crate::digital::sampled::{Step, run_loop};
use crate::digital::sizing::sample_count;
use crate::digital::storage::DigitalRun;
use crate::error::{CoreError, finite_input};
use nalgebra::Vector2;

impl DigitalRun {
    /// Checks that `config` and the constant `target` (`None`: a moving reference) are those
    /// this run holds, e.g. the settings a Python run object restores beside it.
    ///
    /// # Errors
    /// The first field that differs, named (`axis`, `period`, ..., `target`).
    pub fn check_config(&self, config: &Config, target: Option<f64>) -> Result<(), CoreError> {
        let (a, b) = (&self.config, config);
        let fields: [(&'static str, bool); 12] = [
            ("axis", a.axis == b.axis),
            ("period", a.period == b.period),
            ("observer", a.observer == b.observer),
            ("gain", a.gain == b.gain),
            ("counts_per_rev", a.counts_per_rev == b.counts_per_rev),
            ("noise_std", a.noise_std == b.noise_std),
            ("seed", a.seed == b.seed),
            ("delay", a.delay == b.delay),
            ("u_max", a.u_max == b.u_max),
            ("coulomb", a.coulomb == b.coulomb),
            ("backlash", a.backlash == b.backlash),
            ("max_samples", a.max_samples == b.max_samples),
        ];
        if let Some((name, _)) = fields.iter().find(|(_, same)| !same) {
            return Err(CoreError::input(
                name,
                "differs from the configuration the run was made with",
            ));
        }
        if self.target != target {
            return Err(CoreError::input(
                "target",
                format!(
                    "the run's reference is {}, got {}",
                    self.target
                        .map_or_else(|| "moving".to_string(), |x| format!("the constant {x}")),
                    target.map_or_else(
                        || "a moving one".to_string(),
                        |x| format!("the constant {x}")
                    )
                ),
            ));
        }
        Ok(())
    }

    /// Checks that this is a run the loop could have produced under its `config` (e.g. a run
    /// rebuilt from its arrays): the configuration as [`crate::digital::simulate`] checks it (plant, sensor,
    /// saturation, defects, observer stability, the bound on the samples), `t_k = k h` for the
    /// `n` samples of `[0, t_end]`, every part of its length (`n`; `reference` `n + 1`;
    /// `other` `n` and `other_end` present exactly with backlash) and finite, `relay` in
    /// {-1, 0, 1}, `estimate` of position `y`, `u` the held law of `relay` and `reference`
    /// (one sample later, 0 first, with the delay), and a constant `target` only if every
    /// reference row is `[target, 0, 0]`; then the replay: the loop run again from `x[0]`
    /// must give back every sample and the end state bit for bit (it costs what the run
    /// cost and stops within [`crate::digital::sampled::CANCEL_EVERY`] samples of the first
    /// difference).
    ///
    /// # Errors
    /// The first violation, naming the part (`t`, `x`, `u`, `relay`, `reference`, ...); for
    /// the replay, the part and the first sample it does not give back.
    pub fn validate(&self) -> Result<(), CoreError> {
        let cfg = &self.config;
        cfg.prepare()?;
        sample_count(self.t_end, cfg.period, cfg.max_samples)?;
        let n = check_samples(cfg.period, self.t_end, &self.t, &self.x, &self.u)?;
        let len = |name: &'static str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(CoreError::input(
                    name,
                    format!(
                        "must have {want} entries (one per sample{}), got {got}",
                        if want > n { " and one at t_end" } else { "" }
                    ),
                ))
            }
        };
        len("y", self.y.len(), n)?;
        len("estimate", self.estimate.len(), n)?;
        len("relay", self.relay.len(), n)?;
        len("reference", self.reference.len(), n + 1)?;
        len("envelope", self.envelope.len(), n)?;
        let geared = cfg.backlash.is_some();
        if geared {
            len("other", self.other.len(), n)?;
        } else if !self.other.is_empty() || self.other_end.is_some() {
            return Err(CoreError::input(
                "other",
                "a run without backlash has no other body",
            ));
        }
        if geared && self.other_end.is_none() {
            return Err(CoreError::input(
                "other_end",
                "a run with backlash needs the other body's state at t_end",
            ));
        }
        all_finite("y", self.y.iter().copied())?;
        all_finite("estimate", self.estimate.iter().flat_map(|e| [e[0], e[1]]))?;
        if let Some(k) = (0..n).find(|&k| self.estimate[k][0] != self.y[k]) {
            return Err(CoreError::input(
                "estimate",
                format!(
                    "the position used by the controller is the measurement: estimate[{k}] has \
                     {}, y[{k}] = {}",
                    self.estimate[k][0], self.y[k]
                ),
            ));
        }
        if let Some(k) = self.relay.iter().position(|s| !(-1..=1).contains(s)) {
            return Err(CoreError::input(
                "relay",
                format!("must be -1, 0 or 1, got {} at {k}", self.relay[k]),
            ));
        }
        all_finite("reference", self.reference.iter().flatten().copied())?;
        all_finite("envelope", self.envelope.iter().flatten().copied())?;
        all_finite("other", self.other.iter().flat_map(|v| [v[0], v[1]]))?;
        for (name, v) in [("x_end", Some(self.x_end)), ("other_end", self.other_end)] {
            if let Some(v) = v {
                finite_input(name, v[0])?;
                finite_input(name, v[1])?;
            }
        }
        self.check_law()?;
        if let Some(xd) = self.target {
            let xd = finite_input("target", xd)?;
            if let Some(k) = self.reference.iter().position(|r| *r != [xd, 0.0, 0.0]) {
                return Err(CoreError::input(
                    "target",
                    format!(
                        "a constant target {xd} needs every reference row to be [{xd}, 0, 0], \
                         row {k} is {:?} (pass no target for a moving reference)",
                        self.reference[k]
                    ),
                ));
            }
        }
        self.check_replay()
    }

    /// Runs the loop again from `x[0]` with the run's configuration, horizon and reference
    /// (the constant target, or the stored rows), comparing each sample as it comes (on parts
    /// of checked lengths); the first part that differs is the error.
    fn check_replay(&self) -> Result<(), CoreError> {
        let n = self.t.len();
        let stop = Cancel::new();
        let mut first: Option<CoreError> = None;
        let mut k = 0;
        let sink = |st: &Step| {
            if first.is_none()
                && let Some((part, want, got)) = self.sample_difference(k, st)
            {
                first = Some(not_replayed(part, k, &want, &got));
                stop.cancel();
            }
            k += 1;
        };
        let end = if let Some(xd) = self.target {
            run_loop(&self.config, self.x[0], self.t_end, n, &xd, sink, &stop)?
        } else {
            let rows = Rows(&self.reference);
            run_loop(&self.config, self.x[0], self.t_end, n, &rows, sink, &stop)?
        };
        if let Some(e) = first {
            return Err(e);
        }
        let Some((x_end, other_end, _)) = end else {
            return Err(CoreError::input(
                "samples",
                "the replay stopped before the end of the run",
            ));
        };
        if !same(&[x_end[0], x_end[1]], &[self.x_end[0], self.x_end[1]]) {
            return Err(CoreError::input(
                "x_end",
                format!(
                    "is not the loop's: the replay from x[0] ends at {:?}, the run holds {:?}",
                    [x_end[0], x_end[1]],
                    [self.x_end[0], self.x_end[1]]
                ),
            ));
        }
        let pair = |v: Option<Vector2<f64>>| v.map(|v| [v[0], v[1]]);
        let (want, got) = (pair(other_end), pair(self.other_end));
        if want.map(|w| w.map(f64::to_bits)) != got.map(|g| g.map(f64::to_bits)) {
            return Err(CoreError::input(
                "other_end",
                format!(
                    "is not the loop's: the replay from x[0] ends at {want:?}, the run holds \
                     {got:?}"
                ),
            ));
        }
        Ok(())
    }

    /// The first part of stored sample `k` that is not the replay's step `st`: its name, the
    /// replay's values and the stored ones (without allocating while they agree).
    fn sample_difference(&self, k: usize, st: &Step) -> Option<(&'static str, Vec<f64>, Vec<f64>)> {
        let v2 = |v: Vector2<f64>| [v[0], v[1], 0.0, 0.0];
        let one = |v: f64| [v, 0.0, 0.0, 0.0];
        let r = |v: [f64; 3]| [v[0], v[1], v[2], 0.0];
        let none = [0.0; 4];
        let other = (
            st.other.map_or(none, v2),
            self.other.get(k).map_or(none, |&v| v2(v)),
        );
        let parts: [(&'static str, usize, [f64; 4], [f64; 4]); 9] = [
            ("t", 1, one(st.t), one(self.t[k])),
            ("x", 2, v2(st.x), v2(self.x[k])),
            ("other", 2, other.0, other.1),
            ("y", 1, one(st.y), one(self.y[k])),
            ("estimate", 2, v2(st.estimate), v2(self.estimate[k])),
            ("relay", 1, one(st.relay.into()), one(self.relay[k].into())),
            ("u", 1, one(st.u), one(self.u[k])),
            ("reference", 3, r(st.reference), r(self.reference[k])),
            ("envelope", 4, st.envelope, self.envelope[k]),
        ];
        parts
            .into_iter()
            .find(|(_, n, w, g)| !same(&w[..*n], &g[..*n]))
            .map(|(name, n, w, g)| (name, w[..n].to_vec(), g[..n].to_vec()))
    }
}

/// The stored reference rows as the loop's reference (the replay of a moving reference).
struct Rows<'a>(&'a [[f64; 3]]);

impl SampledReference for Rows<'_> {
    fn at(&self, k: usize, _t: f64) -> [f64; 3] {
        self.0[k]
    }
}

/// The same bits, value by value.
fn same(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The error of a stored sample the replay does not give back.
fn not_replayed(part: &'static str, k: usize, want: &[f64], got: &[f64]) -> CoreError {
    CoreError::input(
        part,
        format!(
            "{part}[{k}] is not the loop's: the replay from x[0] with the run's configuration, \
             horizon and reference gives {want:?}, the run holds {got:?}"
        ),
    )
}

impl DigitalRun {
    /// Checks that `u` is the held law of `relay` and `reference` (with the delay: one sample
    /// later, and 0 during the first period), on parts of checked lengths.
    fn check_law(&self) -> Result<(), CoreError> {
        let cfg = &self.config;
        let law = Law::of_axis(&cfg.axis, cfg.u_max);
        let n = self.t.len();
        for k in 0..n {
            let Some(j) = (if cfg.delay { k.checked_sub(1) } else { Some(k) }) else {
                if self.u[0] != 0.0 {
                    return Err(CoreError::input(
                        "u",
                        format!(
                            "u[0] must be 0 with the one-sample delay (nothing is applied during \
                             the first period), got {}",
                            self.u[0]
                        ),
                    ));
                }
                continue;
            };
            let want = law.held(self.relay[j], self.reference[j]);
            if self.u[k] != want {
                return Err(CoreError::input(
                    "u",
                    format!(
                        "u[{k}] = {} is not the held control {want} of relay[{j}] and \
                         reference[{j}]{}",
                        self.u[k],
                        if cfg.delay { " (one-sample delay)" } else { "" }
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Refuses a non-finite value among `values`, naming the part.
fn all_finite(name: &'static str, mut values: impl Iterator<Item = f64>) -> Result<(), CoreError> {
    if values.all(f64::is_finite) {
        Ok(())
    } else {
        Err(CoreError::input(name, "values must be finite"))
    }
}

/// Checks samples `(t, x, u)` of a run with period `h` over `[0, t_end]`: `n` samples as
/// [`sample_count`] gives, `t_k = k h` (to 1e-9 h), all finite. Returns `n`.
fn check_samples(
    h: f64,
    t_end: f64,
    t: &[f64],
    x: &[Vector2<f64>],
    u: &[f64],
) -> Result<usize, CoreError> {
    let n = sample_count(t_end, h, u64::MAX)?;
    if t.len() != n {
        return Err(CoreError::input(
            "t",
            format!(
                "must hold the {n} sampling instants k*period < t_end (period = {h}, t_end = \
                 {t_end}), got {} values",
                t.len()
            ),
        ));
    }
    if let Some(k) = (0..n).find(|&k| !t[k].is_finite() || (t[k] - k as f64 * h).abs() > 1e-9 * h) {
        return Err(CoreError::input(
            "t",
            format!(
                "must be the sorted sampling instants t_k = k*period (period = {h}): t[{k}] = {}, \
                 expected {}",
                t[k],
                k as f64 * h
            ),
        ));
    }
    if x.len() != n || u.len() != n {
        return Err(CoreError::input(
            "samples",
            format!(
                "t, x and u must have the same length {n}, got x: {}, u: {}",
                x.len(),
                u.len()
            ),
        ));
    }
    if let Some(k) = x
        .iter()
        .position(|v| !(v[0].is_finite() && v[1].is_finite()))
    {
        return Err(CoreError::input(
            "x",
            format!("must be finite, got {:?} at {k}", [x[k][0], x[k][1]]),
        ));
    }
    if let Some(k) = u.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::input(
            "u",
            format!("must be finite, got {} at {k}", u[k]),
        ));
    }
    Ok(n)
}
