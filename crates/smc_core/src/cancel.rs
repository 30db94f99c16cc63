//! Cooperative cancellation of long loops: a flag set by whoever watches for Ctrl-C (the
//! Python binding's guard) and polled by the core between slices of work.
//!
//! The core never looks at signals itself: it only checks [`Cancel::is_cancelled`] (one
//! relaxed atomic load) between chunks of samples, stops scheduling new work once it is set,
//! and reports exactly which samples ran ([`Ran`]), so that the caller can mark the others
//! "not run" and decide between a partial result and an exception.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

/// A cancellation token: cheap to poll from many threads (`&Cancel` is `Send + Sync`).
#[derive(Debug, Default)]
pub struct Cancel {
    flag: AtomicBool,
}

/// A token that is never cancelled, for callers without an interrupt source.
pub static NEVER: Cancel = Cancel::new();

impl Cancel {
    /// A token not yet cancelled.
    pub const fn new() -> Self {
        Self {
            flag: AtomicBool::new(false),
        }
    }

    /// Asks every loop polling this token to stop at its next check.
    pub fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    /// Whether [`Cancel::cancel`] was called.
    #[inline]
    pub fn is_cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }
}

/// Which samples of a call ran to completion: disjoint, sorted, merged ranges of indices
/// relative to the call's first sample, and whether the call was cancelled.
///
/// A sample is in `ranges` only if its outputs were written in full; every other sample's
/// outputs are untouched.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ran {
    /// Samples that ran, as half-open ranges.
    pub ranges: Vec<Range<usize>>,
    /// The call of `total` samples.
    pub total: usize,
}

impl Ran {
    /// Every one of `total` samples ran.
    #[allow(clippy::single_range_in_vec_init)] // one range of samples, not a Vec of indices
    pub fn all(total: usize) -> Self {
        Self {
            ranges: if total == 0 { vec![] } else { vec![0..total] },
            total,
        }
    }

    /// From the pieces that ran (any order, possibly empty or adjacent), merged.
    pub fn from_pieces(mut pieces: Vec<Range<usize>>, total: usize) -> Self {
        pieces.retain(|r| r.start < r.end);
        pieces.sort_by_key(|r| r.start);
        let mut ranges: Vec<Range<usize>> = Vec::with_capacity(pieces.len());
        for r in pieces {
            match ranges.last_mut() {
                Some(last) if last.end >= r.start => last.end = last.end.max(r.end),
                _ => ranges.push(r),
            }
        }
        Self { ranges, total }
    }

    /// Number of samples that ran.
    pub fn count(&self) -> usize {
        self.ranges.iter().map(ExactSizeIterator::len).sum()
    }

    /// Whether every sample ran.
    pub fn is_complete(&self) -> bool {
        self.count() == self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_merge_in_order() {
        let ran = Ran::from_pieces(vec![8..12, 0..4, 4..6, 12..12, 20..30], 30);
        assert_eq!(ran.ranges, vec![0..6, 8..12, 20..30]);
        assert_eq!(ran.count(), 20);
        assert!(!ran.is_complete());
        assert!(Ran::all(5).is_complete());
        assert_eq!(Ran::all(0).ranges, Vec::<Range<usize>>::new());
        assert!(Ran::all(0).is_complete());
    }

    #[test]
    fn a_token_is_shared_across_threads() {
        let c = Cancel::new();
        assert!(!c.is_cancelled());
        std::thread::scope(|s| {
            s.spawn(|| c.cancel());
        });
        assert!(c.is_cancelled());
        assert!(!NEVER.is_cancelled());
    }
}
