//! Interval arithmetic with outward rounding and a first derivative, for guaranteed zero
//! isolation of the closed forms of [`crate::margin`].
//!
//! An [`Iv`] `[lo, hi]` encloses a real number: every operation rounds its bounds outward
//! (to the neighbouring double, two ulps for `ln`, whose library value is within one ulp), so
//! the exact result of the operation on any numbers inside the operands lies inside the
//! result. A [`Dual`] carries an enclosure of a function's value and of its derivative
//! (forward mode), evaluated on a whole interval of its argument. On a cell `[a, b]`:
//! * if the value's enclosure excludes 0, the function has no zero there;
//! * if the derivative's enclosure excludes 0, the function is strictly monotone there and
//!   has at most one zero, present exactly when the enclosures at `a` and `b` have opposite
//!   strict signs (or one of them contains 0);
//! * otherwise the cell is halved ([`zeros`]).
//!
//! [`Real`] is implemented by `f64` and by [`Dual`], so that a closed form written once
//! (e.g. [`crate::axis::gamma_plus_of`]) is evaluated both ways.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The neighbouring doubles (`f64::next_up`/`next_down`, written out for the crate's MSRV).
trait Ulp {
    fn up(self) -> Self;
    fn down(self) -> Self;
}

impl Ulp for f64 {
    fn up(self) -> f64 {
        if self.is_nan() || self == f64::INFINITY {
            self
        } else if self == 0.0 {
            f64::from_bits(1)
        } else if self > 0.0 {
            f64::from_bits(self.to_bits() + 1)
        } else {
            f64::from_bits(self.to_bits() - 1)
        }
    }
    fn down(self) -> f64 {
        -(-self).up()
    }
}

/// A closed interval `[lo, hi]` of reals; NaN bounds mean "unknown" (anything).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iv {
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Iv {
    /// `[lo, hi]`.
    pub const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    /// The degenerate interval `[v, v]`.
    pub const fn point(v: f64) -> Self {
        Self { lo: v, hi: v }
    }

    /// Every real: the result of an operation whose enclosure is unknown.
    pub const ENTIRE: Self = Self {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// Whether the interval may contain 0 (true for unknown bounds).
    pub fn contains_zero(self) -> bool {
        !(self.lo > 0.0 || self.hi < 0.0)
    }

    /// The intersection (either operand when the other is unknown).
    #[must_use]
    pub fn intersect(self, o: Self) -> Self {
        if self.lo.is_nan() || self.hi.is_nan() {
            return o;
        }
        if o.lo.is_nan() || o.hi.is_nan() {
            return self;
        }
        Self::new(self.lo.max(o.lo), self.hi.min(o.hi))
    }

    /// `ln(1 + x)`; `-inf` as lower bound when the interval reaches -1, unknown when no
    /// element is above -1.
    #[must_use]
    pub fn ln_1p(self) -> Self {
        if self.hi.is_nan() || self.hi <= -1.0 {
            return Self::ENTIRE;
        }
        let lo = if self.lo > -1.0 {
            self.lo.ln_1p().down().down()
        } else {
            f64::NEG_INFINITY
        };
        Self::new(lo, self.hi.ln_1p().up().up())
    }

    /// Whether every element is `> 0`.
    pub fn positive(self) -> bool {
        self.lo > 0.0
    }

    /// Whether every element is `< 0`.
    pub fn negative(self) -> bool {
        self.hi < 0.0
    }

    fn rounded(lo: f64, hi: f64) -> Self {
        if lo.is_nan() || hi.is_nan() {
            Self::ENTIRE
        } else {
            Self::new(lo.down(), hi.up())
        }
    }

    /// Natural logarithm; `-inf` as lower bound when the interval reaches 0, unknown when
    /// no element is positive.
    #[must_use]
    pub fn ln(self) -> Self {
        if self.hi.is_nan() || self.hi <= 0.0 {
            return Self::ENTIRE;
        }
        let lo = if self.lo > 0.0 {
            self.lo.ln().down().down()
        } else {
            f64::NEG_INFINITY
        };
        Self::new(lo, self.hi.ln().up().up())
    }
}

impl Add for Iv {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::rounded(self.lo + o.lo, self.hi + o.hi)
    }
}

impl Sub for Iv {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::rounded(self.lo - o.hi, self.hi - o.lo)
    }
}

impl Neg for Iv {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.hi, -self.lo)
    }
}

impl Mul for Iv {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        if p.iter().any(|v| v.is_nan()) {
            return Self::ENTIRE; // 0 x inf
        }
        let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::rounded(lo, hi)
    }
}

impl Div for Iv {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        if o.contains_zero() {
            return Self::ENTIRE;
        }
        let q = [
            self.lo / o.lo,
            self.lo / o.hi,
            self.hi / o.lo,
            self.hi / o.hi,
        ];
        if q.iter().any(|v| v.is_nan()) {
            return Self::ENTIRE;
        }
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Self::rounded(lo, hi)
    }
}

/// Enclosures of a function's value `v` and derivative `d` on an interval of its argument.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual {
    /// Value.
    pub v: Iv,
    /// Derivative with respect to the argument.
    pub d: Iv,
}

impl Dual {
    /// The argument itself on the interval `x` (derivative 1).
    pub const fn var(x: Iv) -> Self {
        Self {
            v: x,
            d: Iv::point(1.0),
        }
    }
}

/// The arithmetic a closed form needs, for `f64` (plain evaluation) and [`Dual`] (enclosures
/// of the value and derivative).
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant.
    fn cst(v: f64) -> Self;
    /// Natural logarithm.
    #[must_use]
    fn ln(self) -> Self;
    /// `ln(num/den)`, given also `diff = num - den` in a form free of cancellation: `f64`
    /// evaluates `(num/den).ln()` (the engine's values, bit for bit), [`Dual`] the equal
    /// `ln_1p(diff/den)`, whose enclosure does not widen with `num` and `den` sharing a
    /// large term (the dependency problem of interval arithmetic).
    fn ln_quotient(num: Self, den: Self, diff: Self) -> Self;
}

impl Real for f64 {
    fn cst(v: f64) -> Self {
        v
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn ln_quotient(num: Self, den: Self, _diff: Self) -> Self {
        (num / den).ln()
    }
}

impl Add for Dual {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
}

impl Sub for Dual {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
}

impl Neg for Dual {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            v: -self.v,
            d: -self.d,
        }
    }
}

impl Mul for Dual {
    type Output = Self;
    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
        }
    }
}

impl Div for Dual {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        Self {
            v: q,
            d: (self.d - q * o.d) / o.v,
        }
    }
}

impl Real for Dual {
    fn cst(v: f64) -> Self {
        Self {
            v: Iv::point(v),
            d: Iv::point(0.0),
        }
    }
    fn ln(self) -> Self {
        Self {
            v: self.v.ln(),
            d: self.d / self.v,
        }
    }
    fn ln_quotient(_num: Self, den: Self, diff: Self) -> Self {
        let q = diff / den;
        Self {
            v: q.v.ln_1p(),
            d: q.d / (Iv::point(1.0) + q.v),
        }
    }
}

/// Halvings of a cell before it is given up as unresolved (a tangency or a zero closer to
/// another than `2^-MAX_DEPTH` of the cell).
pub const MAX_DEPTH: u32 = 64;

/// Cells examined per call at most (a guard; the remaining cells are kept as unresolved).
pub const MAX_CELLS: usize = 4096;

/// A cell is not halved further once the enclosure of its value is at most this many times
/// wider than those at its ends: the width is then rounding, which halving does not shrink
/// (e.g. a function that stays within rounding of 0).
pub const ROUNDING_RATIO: f64 = 4.0;

fn width(i: Iv) -> f64 {
    i.hi - i.lo
}

/// The zeros of a function on `[lo, hi]`, with a guarantee that none is missed: `g` gives
/// enclosures of the value and derivative on a cell (module documentation). Each isolated
/// zero is pushed to `out`, bisected on the enclosures at points (to a point whose enclosure
/// contains 0, or to adjacent doubles: [`refine`]); for every cell left unresolved (a double
/// zero or a function within rounding of 0 across the cell ([`ROUNDING_RATIO`]), or
/// [`MAX_DEPTH`]/[`MAX_CELLS`] reached) both of its ends are pushed, so that a caller that
/// tests the sign or label between consecutive candidates cannot miss a change. Returns the
/// number of unresolved cells.
pub fn zeros(g: impl Fn(Iv) -> Dual, lo: f64, hi: f64, out: &mut Vec<f64>) -> usize {
    let mut unresolved = 0;
    let mut stack = vec![(lo, hi, 0u32)];
    let mut cells = 0usize;
    while let Some((a, b, depth)) = stack.pop() {
        cells += 1;
        if cells > MAX_CELLS {
            out.extend([a, b]);
            unresolved += 1;
            continue;
        }
        let e = g(Iv::new(a, b));
        let mid = a + (b - a) / 2.0;
        // Mean-value form: g([a, b]) lies in g(mid) + g'([a, b]) ([a, b] - mid), much tighter
        // than the direct enclosure when the closed form repeats its argument.
        let offsets = Iv::point(a) - Iv::point(mid);
        let spread = Iv::new(offsets.lo, (Iv::point(b) - Iv::point(mid)).hi);
        let v = e.v.intersect(g(Iv::point(mid)).v + e.d * spread);
        if !v.contains_zero() {
            continue;
        }
        let (ga, gb) = (g(Iv::point(a)).v, g(Iv::point(b)).v);
        if ga.contains_zero() {
            out.push(a);
        }
        if gb.contains_zero() {
            out.push(b);
        }
        if !e.d.contains_zero() {
            if (ga.negative() && gb.positive()) || (ga.positive() && gb.negative()) {
                out.push(refine(&g, a, b, ga.negative()));
            }
            continue;
        }
        // Halving stops only where it cannot help: the enclosure is as narrow as rounding
        // makes it (a function within rounding of 0 across the cell), or the cell is tiny.
        let rounding = width(v) <= ROUNDING_RATIO * width(ga).max(width(gb));
        if rounding || depth >= MAX_DEPTH || mid <= a || mid >= b {
            out.extend([a, b]);
            unresolved += 1;
            continue;
        }
        stack.push((mid, b, depth + 1));
        stack.push((a, mid, depth + 1));
    }
    unresolved
}

/// Bisection of a strict sign change on `[a, b]` (`g` negative at `a` when `a_negative`, of
/// the other sign at `b`) on the enclosures at points: returns the first point whose
/// enclosure contains 0 (a zero to within rounding), or `b` once `a` and `b` are adjacent.
/// The enclosures, not a plain evaluation, decide the side, so the point is consistent with
/// the cells [`zeros`] excluded (a plain evaluation of another form of the function may
/// change sign a few ulps away).
pub fn refine(g: &impl Fn(Iv) -> Dual, mut a: f64, mut b: f64, a_negative: bool) -> f64 {
    for _ in 0..2100 {
        let m = a + (b - a) / 2.0;
        if m <= a || m >= b {
            break;
        }
        let e = g(Iv::point(m)).v;
        if e.contains_zero() {
            return m;
        }
        if e.negative() == a_negative {
            a = m;
        } else {
            b = m;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cubic<T: Real>(x: T) -> T {
        // (x - 0.3)(x - 0.3 - 1e-9)(x + 2): two zeros 1e-9 apart, one far away.
        (x - T::cst(0.3)) * (x - T::cst(0.3 + 1e-9)) * (x + T::cst(2.0))
    }

    #[test]
    fn enclosures_contain_the_values() {
        let f = |x: Dual| (x * x + Dual::cst(1.0)).ln() / (x + Dual::cst(3.0));
        let (a, b) = (0.2, 0.7);
        let e = f(Dual::var(Iv::new(a, b)));
        for i in 0..=100 {
            let x = a + (b - a) * f64::from(i) / 100.0;
            let v = (x * x + 1.0).ln() / (x + 3.0);
            let dv = (2.0 * x / (x * x + 1.0)) / (x + 3.0) - v / (x + 3.0);
            assert!(e.v.lo <= v && v <= e.v.hi, "{x}");
            assert!(e.d.lo <= dv && dv <= e.d.hi, "{x}");
        }
        assert!(Iv::new(-1.0, 2.0).ln().lo == f64::NEG_INFINITY);
        assert_eq!(Iv::new(1.0, 2.0) / Iv::new(-1.0, 1.0), Iv::ENTIRE);
    }

    #[test]
    fn close_zeros_are_both_found_and_none_invented() {
        let mut out = Vec::new();
        let g = |x: Iv| cubic(Dual::var(x));
        let unresolved = zeros(g, -3.0, 3.0, &mut out);
        assert_eq!(unresolved, 0);
        out.sort_by(f64::total_cmp);
        assert_eq!(out.len(), 3, "{out:?}");
        assert!((out[0] + 2.0).abs() < 1e-15);
        assert!((out[1] - 0.3).abs() < 1e-15, "{}", out[1]);
        assert!((out[2] - 0.3 - 1e-9).abs() < 1e-15, "{}", out[2]);
        // A sampling grid of 256 cells sees no sign change between the two close zeros.
        let grid: Vec<f64> = (0..=256)
            .map(|i| -3.0 + 6.0 * f64::from(i) / 256.0)
            .collect();
        let changes = grid
            .windows(2)
            .filter(|w| (cubic(w[0]) > 0.0) != (cubic(w[1]) > 0.0))
            .count();
        assert_eq!(changes, 1);
        let mut none = Vec::new();
        let pos = |x: Iv| {
            let x = Dual::var(x);
            x * x + Dual::cst(1.0)
        };
        assert_eq!(zeros(pos, -3.0, 3.0, &mut none), 0);
        assert!(none.is_empty());
    }

    #[test]
    fn the_cell_guard_stops_a_function_zero_everywhere() {
        // x*x - x*x is 0 at every point, while its enclosures on a cell (value and derivative)
        // straddle 0 without being rounding-dominated: every cell is halved, so only the
        // MAX_CELLS guard ends the search. The cells left are reported as unresolved with both
        // ends among the candidates, and the work stays bounded.
        let calls = std::cell::Cell::new(0usize);
        let g = |x: Iv| {
            calls.set(calls.get() + 1);
            let x = Dual::var(x);
            x * x - x * x
        };
        let mut out = Vec::new();
        let unresolved = zeros(g, 0.0, 1.0, &mut out);
        assert!(unresolved > 0, "the guard must report unresolved cells");
        assert!(
            calls.get() <= 4 * (MAX_CELLS + 1),
            "{} evaluations",
            calls.get()
        );
        out.sort_by(f64::total_cmp);
        out.dedup();
        assert_eq!((out[0], out[out.len() - 1]), (0.0, 1.0));
        // The search runs depth first from the left: the right half, never examined, is
        // handed back whole, by its ends.
        assert!(out.contains(&0.5), "{:?}", &out[out.len() - 4..]);
        assert!(unresolved >= 2);
    }

    #[test]
    fn zeros_between_two_zero_ends_are_found() {
        // x (x - 0.5) (x - 1) on [0, 1]: both ends are zeros, and so is the middle.
        let g = |x: Iv| {
            let x = Dual::var(x);
            x * (x - Dual::cst(0.5)) * (x - Dual::cst(1.0))
        };
        let mut out = Vec::new();
        assert_eq!(zeros(g, 0.0, 1.0, &mut out), 0);
        assert!(out.iter().any(|&z| (z - 0.5).abs() < 1e-15), "{out:?}");
        assert!(out.contains(&0.0) && out.contains(&1.0), "{out:?}");
    }

    #[test]
    fn a_double_zero_is_kept_as_a_candidate() {
        let sq = |x: Iv| {
            let y = Dual::var(x) - Dual::cst(0.3);
            y * y
        };
        let mut out = Vec::new();
        let unresolved = zeros(sq, 0.0, 1.0, &mut out);
        assert!(unresolved >= 1);
        assert!(out.iter().any(|&z| (z - 0.3).abs() < 1e-12), "{out:?}");
        assert!(out.iter().all(|&z| (z - 0.3).abs() < 1e-6), "{out:?}");
    }
}
