//! Detection of a geometric accumulation of switchings (a Zeno point) from the recent events.
//!
//! The events are logged as signatures `(axis, which event function)` with their times. An
//! accumulation is a pattern of period `p` (`1 <= p <= 4n`) repeated over the last three periods
//! whose durations `P2 > P1 > P0` (newest last) shrink geometrically: `rho_a = P0/P1` and
//! `rho_b = P1/P2` both at most [`RATIO_MAX`] and within [`RATIO_SPREAD`] of each other. With
//! `rho = max(rho_a, rho_b)` the remaining switchings take
//!
//! `tau = P0 (rho + rho^2 + ...) = P0 rho / (1 - rho)`,
//!
//! so the accumulation point is `t* in [t, t + tau]` (within the geometric model). The
//! continuation is taken once `tau <= tol_t` ([`time_tolerance`]): every axis of the pattern is
//! put on its limit set at the current time (the origin `e = 0` if the pattern has an axis
//! crossing of it, otherwise its sliding line), which moves the state by at most the axis's
//! current excursion from that set (itself shrinking with the series) and the time by at most
//! `tau`; the sliding set is then decided jointly ([`super::filippov`]). A slowly decaying
//! oscillation (a decoupled axis: crossing intervals ~ `1/k`) never reaches `tau <= tol_t`
//! within any event budget, so the exact engine's runs are unaffected.

use super::machine::Which;

/// Largest period ratio of a geometric accumulation.
pub(super) const RATIO_MAX: f64 = 0.95;
/// Largest difference of the two period ratios.
pub(super) const RATIO_SPREAD: f64 = 0.05;

/// The time within which the remaining switchings of a detected series must fit before the
/// continuation: `1e-9 max(1, t)` s (a few thousand ulps of `t` above the event-location
/// resolution, far below any time scale of the plant).
pub(super) fn time_tolerance(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

/// A detected accumulation.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Series {
    /// Remaining time of the series, s (the accumulation point is within it).
    pub(super) tau: f64,
    /// The axes of the pattern and their limit set (`true`: the origin, `false`: the line).
    pub(super) limits: Vec<(usize, bool)>,
}

/// The recent events, newest last: at most `cap`, in a ring whose entries are written twice,
/// at `i` and `i + cap`, so that the last `len` are always one slice
/// (`buf[start..start + len]`, [`History::detect`] reads it at every event).
#[derive(Debug, Clone, Default)]
pub(super) struct History {
    buf: Vec<(f64, usize, Which)>,
    start: usize,
    len: usize,
    cap: usize,
}

impl History {
    /// A log long enough for three periods of up to `4n` events.
    pub(super) fn new(n: usize) -> Self {
        let cap = 12 * n + 1;
        Self {
            buf: vec![(0.0, 0, Which::Cross); 2 * cap],
            start: 0,
            len: 0,
            cap,
        }
    }

    pub(super) fn push(&mut self, t: f64, axis: usize, which: Which) {
        let at = (self.start + self.len) % self.cap;
        if self.len < self.cap {
            self.len += 1;
        } else {
            self.start = (self.start + 1) % self.cap;
        }
        self.buf[at] = (t, axis, which);
        self.buf[at + self.cap] = (t, axis, which);
    }

    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    /// The geometric series ending at the newest event, if any, and whether its remaining time
    /// is within `tol_t` (module docs); the shortest period that fits is taken.
    pub(super) fn detect(&self, n: usize, tol_t: f64) -> Option<Series> {
        let (log, len) = (&self.buf[self.start..self.start + self.len], self.len);
        let at = |k: usize| log[len - 1 - k];
        for p in 1..=(4 * n) {
            if len < 3 * p + 1 {
                break;
            }
            // No period from `p` on fits: `tau = P0 rho / (1 - rho) >= P0 rho >= P0^2 / P1`
            // (`rho >= P0 / P1`) and `P1 <= t`, the newest time, so once `P0^2 > 2 tol_t t`
            // every fit has
            // `tau > tol_t` (by a factor of 2, far above the rounding of `tau`), and `P0`
            // only grows with `p`, so the result is `None` as it would be at the first fit.
            let p0 = at(0).0 - at(p).0;
            if p0 * p0 > 2.0 * tol_t * at(0).0 {
                return None;
            }
            // Every test below only skips `p`, so their order does not change the result:
            // the newest event's signature first (two entries; most `p` fail here), then the
            // periods (four entries; a regular oscillation fails here), then the whole
            // pattern (2 p comparisons).
            let signature = |k: usize| (at(k).1, at(k).2);
            if signature(0) != signature(p) {
                continue;
            }
            let period = |m: usize| at(m * p).0 - at((m + 1) * p).0;
            let (p1, p2) = (period(1), period(2));
            if !(p0 > 0.0 && p1 > p0 && p2 > p1) {
                continue;
            }
            let (ra, rb) = (p0 / p1, p1 / p2);
            if ra > RATIO_MAX || rb > RATIO_MAX || (ra - rb).abs() > RATIO_SPREAD {
                continue;
            }
            if (1..2 * p).any(|k| signature(k) != signature(k + p)) {
                continue;
            }
            let rho = ra.max(rb);
            let tau = p0 * rho / (1.0 - rho);
            if tau > tol_t {
                return None;
            }
            let mut limits: Vec<(usize, bool)> = Vec::new();
            for k in 0..p {
                let (_, axis, which) = at(k);
                let origin = which == Which::Cross;
                match limits.iter_mut().find(|l| l.0 == axis) {
                    Some(l) => l.1 |= origin,
                    None => limits.push((axis, origin)),
                }
            }
            limits.sort_unstable();
            return Some(Series { tau, limits });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(times: &[f64], sigs: &[(usize, Which)]) -> History {
        let mut h = History::new(2);
        for (k, &t) in times.iter().enumerate() {
            let (a, w) = sigs[k % sigs.len()];
            h.push(t, a, w);
        }
        h
    }

    /// Two axes alternating with periods halving: detected once the remaining time
    /// `P0 rho / (1 - rho) = P0` is within the tolerance, with axis 0 at its origin (axis
    /// crossings) and axis 1 on its line.
    #[test]
    fn a_halving_series_is_detected_with_its_limits() {
        let sigs = [(0, Which::Cross), (1, Which::Sigma)];
        let mut t = vec![0.0];
        let mut dt = 1e-6;
        for _ in 0..40 {
            let last = t[t.len() - 1];
            t.push(last + 0.3 * dt);
            t.push(last + dt);
            dt *= 0.5;
        }
        let h = log(&t, &sigs);
        let s = h.detect(2, 1e-9).unwrap();
        assert_eq!(s.limits, vec![(0, true), (1, false)]);
        let remaining = 2e-6 - (t[t.len() - 1]);
        assert!(
            (s.tau - remaining).abs() <= 1e-3 * remaining,
            "{} vs {remaining}",
            s.tau
        );
        // Too early: the same series cut after six periods (remaining time 3e-8 s).
        let early = log(&t[..13], &sigs);
        assert_eq!(early.detect(2, 1e-9), None);
    }

    /// The detection without its early exits (every `p` tested in full, in the order of the
    /// module docs): [`History::detect`] must give the same result.
    fn detect_in_full(h: &History, n: usize, tol_t: f64) -> Option<Series> {
        let log = &h.buf[h.start..h.start + h.len];
        let len = log.len();
        let at = |k: usize| log[len - 1 - k];
        for p in 1..=(4 * n) {
            if len < 3 * p + 1 {
                break;
            }
            let period = |m: usize| at(m * p).0 - at((m + 1) * p).0;
            let (p0, p1, p2) = (period(0), period(1), period(2));
            if !(p0 > 0.0 && p1 > p0 && p2 > p1) {
                continue;
            }
            let (ra, rb) = (p0 / p1, p1 / p2);
            if ra > RATIO_MAX || rb > RATIO_MAX || (ra - rb).abs() > RATIO_SPREAD {
                continue;
            }
            if (0..2 * p).any(|k| (at(k).1, at(k).2) != (at(k + p).1, at(k + p).2)) {
                continue;
            }
            let rho = ra.max(rb);
            let tau = p0 * rho / (1.0 - rho);
            if tau > tol_t {
                return None;
            }
            let mut limits: Vec<(usize, bool)> = Vec::new();
            for k in 0..p {
                let (_, axis, which) = at(k);
                let origin = which == Which::Cross;
                match limits.iter_mut().find(|l| l.0 == axis) {
                    Some(l) => l.1 |= origin,
                    None => limits.push((axis, origin)),
                }
            }
            limits.sort_unstable();
            return Some(Series { tau, limits });
        }
        None
    }

    proptest::proptest! {
        /// Logs of shrinking and regular intervals, repeating and broken patterns, over a ring
        /// shorter than the log: after every event the detection equals the one in full.
        #[test]
        fn the_early_exits_keep_the_result(
            n in 1usize..3,
            start in proptest::prop_oneof![proptest::strategy::Just(0.0), 0.0f64..20.0],
            first in 1e-12f64..1e-2,
            ratio in 0.2f64..1.05,
            pattern in 1usize..5,
            gaps in proptest::collection::vec((0.9f64..1.1, 0usize..12), 1..80),
            // The tolerance on the scale of the intervals (from a series of a few periods
            // from `t = 0` the early exit's bound is nearly tight), or the run's.
            tol in proptest::option::of(-6.0f64..1.0),
        ) {
            let tol_t = tol.map_or(time_tolerance(start), |e| first * 10f64.powf(e));
            let sigs = [(0, Which::Cross), (1, Which::Sigma), (0, Which::Sigma), (1, Which::Cross)];
            let mut h = History::new(n);
            let (mut t, mut dt) = (start, first);
            for (k, &(jitter, broken)) in gaps.iter().enumerate() {
                // Every twelfth event on average breaks the pattern.
                let (a, w) = sigs[if broken == 0 { (k + 1) % 4 } else { k % pattern }];
                h.push(t, a.min(n - 1), w);
                proptest::prop_assert_eq!(h.detect(n, tol_t), detect_in_full(&h, n, tol_t));
                t += dt * jitter;
                dt *= ratio;
            }
        }
    }

    /// Intervals decaying like `1/k` (a decoupled oscillation) are never a geometric series.
    #[test]
    fn a_harmonic_decay_is_not_an_accumulation() {
        let mut t = vec![0.0];
        for k in 1u32..200 {
            t.push(t[t.len() - 1] + 1e-12 / f64::from(k));
        }
        assert_eq!(log(&t, &[(0, Which::Cross)]).detect(1, 1.0), None);
    }
}
