//! A [`DigitalRun`] as bytes (how the Python run object pickles, e.g. for Dask) and back,
//! validated.
//!
//! The format is little-endian and positional, version 1:
//!
//! ```text
//! magic "SMCDRUN" (7 bytes), version u8 = 1
//! config:  b, alpha, beta, d, period: f64; observer: u8 (code); gain: 2 f64;
//!          counts_per_rev: u8 flag + u64; noise_std: f64; seed: u64; delay: u8 (0/1);
//!          u_max: u8 flag + f64; coulomb: f64;
//!          backlash: u8 flag + delta f64 + load_fraction f64 + measured u8 (0 motor, 1 load);
//!          max_samples: u64
//! run:     t_end: f64; target: u8 flag + f64; n: u64;
//!          t (n f64), x (2n), other (2n with backlash, else none), y (n), estimate (2n),
//!          u (n), relay (n i8), reference (3 (n + 1)), envelope (4n), x_end (2),
//!          other_end: u8 flag + 2 f64
//! ```
//!
//! An absent optional still takes its value's bytes (zeros), so every field has a fixed
//! place. [`DigitalRun::from_bytes`] refuses a payload of another length, magic or version,
//! flags other than 0/1 and unknown codes, then builds the configuration through the
//! validating constructors ([`Axis::new`], [`Backlash::new`]) and checks the run with
//! [`DigitalRun::validate`].

use crate::axis::Axis;
use crate::digital::backlash::{Backlash, Measured};
use crate::digital::observer::ObserverKind;
use crate::digital::sampled::{Config, DigitalRun};
use crate::error::CoreError;
use nalgebra::Vector2;

/// First bytes of an encoded run.
pub const MAGIC: &[u8; 7] = b"SMCDRUN";
/// Version of the format written by [`DigitalRun::to_bytes`].
pub const VERSION: u8 = 1;

fn bad(rule: impl Into<String>) -> CoreError {
    CoreError::input("run", rule)
}

struct Writer(Vec<u8>);

impl Writer {
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn opt(&mut self, v: Option<f64>) {
        self.u8(u8::from(v.is_some()));
        self.f64(v.unwrap_or(0.0));
    }
    fn vectors(&mut self, v: &[Vector2<f64>]) {
        for x in v {
            self.f64(x[0]);
            self.f64(x[1]);
        }
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self, what: &str) -> Result<[u8; N], CoreError> {
        let end = self.at + N;
        let chunk = self.bytes.get(self.at..end).ok_or_else(|| {
            bad(format!(
                "the payload ends at byte {} while reading {what} (truncated)",
                self.bytes.len()
            ))
        })?;
        self.at = end;
        Ok(chunk.try_into().expect("N bytes"))
    }
    fn f64(&mut self, what: &str) -> Result<f64, CoreError> {
        Ok(f64::from_le_bytes(self.take::<8>(what)?))
    }
    fn u64(&mut self, what: &str) -> Result<u64, CoreError> {
        Ok(u64::from_le_bytes(self.take::<8>(what)?))
    }
    fn u8(&mut self, what: &str) -> Result<u8, CoreError> {
        Ok(self.take::<1>(what)?[0])
    }
    fn flag(&mut self, what: &str) -> Result<bool, CoreError> {
        match self.u8(what)? {
            0 => Ok(false),
            1 => Ok(true),
            f => Err(bad(format!("the flag of {what} must be 0 or 1, got {f}"))),
        }
    }
    fn opt(&mut self, what: &str) -> Result<Option<f64>, CoreError> {
        let present = self.flag(what)?;
        let v = self.f64(what)?;
        Ok(present.then_some(v))
    }
    fn f64s(&mut self, what: &str, n: usize) -> Result<Vec<f64>, CoreError> {
        (0..n).map(|_| self.f64(what)).collect()
    }
    fn vectors(&mut self, what: &str, n: usize) -> Result<Vec<Vector2<f64>>, CoreError> {
        (0..n)
            .map(|_| Ok(Vector2::new(self.f64(what)?, self.f64(what)?)))
            .collect()
    }
    fn rows<const N: usize>(&mut self, what: &str, n: usize) -> Result<Vec<[f64; N]>, CoreError> {
        (0..n)
            .map(|_| {
                let mut r = [0.0; N];
                for v in &mut r {
                    *v = self.f64(what)?;
                }
                Ok(r)
            })
            .collect()
    }
}

/// Bytes of the fixed part: magic, version, config, `t_end`, target and `n`.
const HEADER: usize = 7 + 1 + 5 * 8 + 1 + 2 * 8 + 9 + 8 + 8 + 1 + 9 + 8 + 18 + 8 + 8 + 9 + 8;

/// Bytes of a run of `n` samples (`None` on overflow).
fn encoded_len(n: u64, backlash: bool) -> Option<u64> {
    // t, y, u: 8; x, estimate: 16; other: 16; relay: 1; reference: 24; envelope: 32.
    let per = 8 * 3 + 16 * 2 + if backlash { 16 } else { 0 } + 1 + 24 + 32;
    n.checked_mul(per)?
        .checked_add(HEADER as u64 + 24 + 16 + 17)
}

impl DigitalRun {
    /// The run as bytes (the format of the [module docs](self)).
    pub fn to_bytes(&self) -> Vec<u8> {
        let c = &self.config;
        let n = self.t.len();
        let cap = encoded_len(n as u64, c.backlash.is_some()).map_or(0, |v| v as usize);
        let mut w = Writer(Vec::with_capacity(cap));
        w.0.extend_from_slice(MAGIC);
        w.u8(VERSION);
        for v in [
            c.axis.b(),
            c.axis.alpha(),
            c.axis.beta(),
            c.axis.d(),
            c.period,
        ] {
            w.f64(v);
        }
        w.u8(c.observer as u8);
        w.f64(c.gain[0]);
        w.f64(c.gain[1]);
        w.u8(u8::from(c.counts_per_rev.is_some()));
        w.u64(c.counts_per_rev.unwrap_or(0));
        w.f64(c.noise_std);
        w.u64(c.seed);
        w.u8(u8::from(c.delay));
        w.opt(c.u_max);
        w.f64(c.coulomb);
        w.u8(u8::from(c.backlash.is_some()));
        let bl = c.backlash.unwrap_or(Backlash {
            delta: 0.0,
            load_fraction: 0.0,
            measured: Measured::Motor,
        });
        w.f64(bl.delta);
        w.f64(bl.load_fraction);
        w.u8(u8::from(bl.measured == Measured::Load));
        w.u64(c.max_samples);
        w.f64(self.t_end);
        w.opt(self.target);
        w.u64(n as u64);
        self.t.iter().for_each(|&v| w.f64(v));
        w.vectors(&self.x);
        w.vectors(&self.other);
        self.y.iter().for_each(|&v| w.f64(v));
        w.vectors(&self.estimate);
        self.u.iter().for_each(|&v| w.f64(v));
        self.relay.iter().for_each(|&s| w.u8(s.to_le_bytes()[0]));
        self.reference.iter().flatten().for_each(|&v| w.f64(v));
        self.envelope.iter().flatten().for_each(|&v| w.f64(v));
        w.vectors(&[self.x_end]);
        w.u8(u8::from(self.other_end.is_some()));
        w.vectors(&[self.other_end.unwrap_or_else(Vector2::zeros)]);
        w.0
    }

    /// The run encoded by [`DigitalRun::to_bytes`], validated ([`DigitalRun::validate`]).
    ///
    /// # Errors
    /// A payload that is not such a run (named `run`: magic, version, length, flags, codes),
    /// a configuration that its constructors refuse (named as they name it), or a run that
    /// [`DigitalRun::validate`] refuses.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, CoreError> {
        let mut r = Reader { bytes, at: 0 };
        if r.take::<7>("the magic").ok().as_ref() != Some(MAGIC) {
            return Err(bad(
                "not an encoded digital run (the payload does not start with \"SMCDRUN\")",
            ));
        }
        let version = r.u8("the version")?;
        if version != VERSION {
            return Err(bad(format!(
                "format version {version} is not supported (this build reads {VERSION})"
            )));
        }
        let (b, alpha, beta, d) = (r.f64("b")?, r.f64("alpha")?, r.f64("beta")?, r.f64("d")?);
        let period = r.f64("period")?;
        let code = r.u8("observer")?;
        let observer = ObserverKind::from_code(code)
            .ok_or_else(|| bad(format!("unknown observer code {code}")))?;
        let gain = [r.f64("gain")?, r.f64("gain")?];
        let counts = r.flag("counts_per_rev")?;
        let counts_per_rev = Some(r.u64("counts_per_rev")?).filter(|_| counts);
        let noise_std = r.f64("noise_std")?;
        let seed = r.u64("seed")?;
        let delay = r.flag("delay")?;
        let u_max = r.opt("u_max")?;
        let coulomb = r.f64("coulomb")?;
        let geared = r.flag("backlash")?;
        let (delta, load_fraction) = (r.f64("backlash")?, r.f64("load_fraction")?);
        let measured = match r.u8("measure")? {
            0 => Measured::Motor,
            1 => Measured::Load,
            m => return Err(bad(format!("unknown measure code {m} (0 motor, 1 load)"))),
        };
        let max_samples = r.u64("max_samples")?;
        let t_end = r.f64("t_end")?;
        let target = r.opt("target")?;
        let n64 = r.u64("the number of samples")?;
        let want = encoded_len(n64, geared);
        if want != Some(bytes.len() as u64) {
            return Err(bad(format!(
                "a run of {n64} samples{} takes {} bytes, the payload has {}",
                if geared { " with backlash" } else { "" },
                want.map_or_else(|| "more than 2^64".to_string(), |v| v.to_string()),
                bytes.len()
            )));
        }
        let n = usize::try_from(n64).map_err(|_| bad("too many samples for this machine"))?;
        let axis = Axis::new(b, alpha, beta, d)?;
        let backlash = if geared {
            Some(Backlash::new(delta, load_fraction, measured)?)
        } else {
            None
        };
        let t = r.f64s("t", n)?;
        let x = r.vectors("x", n)?;
        let other = r.vectors("other", if geared { n } else { 0 })?;
        let y = r.f64s("y", n)?;
        let estimate = r.vectors("estimate", n)?;
        let u = r.f64s("u", n)?;
        let relay = (0..n)
            .map(|_| Ok(i8::from_le_bytes([r.u8("relay")?])))
            .collect::<Result<Vec<i8>, CoreError>>()?;
        let reference = r.rows::<3>("reference", n + 1)?;
        let envelope = r.rows::<4>("envelope", n)?;
        let x_end = r.vectors("x_end", 1)?[0];
        let has_other = r.flag("other_end")?;
        let other_end = Some(r.vectors("other_end", 1)?[0]).filter(|_| has_other);
        let run = Self {
            config: Config {
                axis,
                period,
                observer,
                gain,
                counts_per_rev,
                noise_std,
                seed,
                delay,
                u_max,
                coulomb,
                backlash,
                max_samples,
            },
            t_end,
            t,
            x,
            other,
            y,
            estimate,
            u,
            relay,
            reference,
            envelope,
            x_end,
            other_end,
            target,
        };
        run.validate()?;
        Ok(run)
    }
}
