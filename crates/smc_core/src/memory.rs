//! The memory budget: every run, batch, grid and sweep states its worst-case bytes before it
//! starts, and a request above the budget is refused up front, naming the argument that sets
//! its size, the bytes needed and the budget.
//!
//! The budget is, by priority: the per-call value (`memory_budget=` in Python), the
//! environment variable [`ENV`] (`CRUISE_SMC_MEMORY_BUDGET`), or [`DEFAULT_FRACTION`] (50%) of
//! the physical memory. Both the per-call value and the variable are written as by
//! [`parse_size`]: bytes (`"1000000"`), with a binary suffix `k`, `M`, `G`, `T` (`"512M"`,
//! `"1.5G"`, optionally followed by `B` or `iB`), or a percentage of the physical memory
//! (`"25%"`). The physical memory is `MemTotal` of `/proc/meminfo` on Linux; where it is not
//! known (other systems, or no `/proc`), the default budget is [`FALLBACK_BUDGET`] (4 GiB).

use crate::error::CoreError;
use crate::mode::Event;
use std::fmt;
use std::sync::OnceLock;

/// The environment variable that sets the budget for every call without `memory_budget=`.
pub const ENV: &str = "CRUISE_SMC_MEMORY_BUDGET";
/// Default budget as a fraction of the physical memory.
pub const DEFAULT_FRACTION: f64 = 0.5;
/// Default budget where the physical memory is unknown, bytes (4 GiB).
pub const FALLBACK_BUDGET: u64 = 4 << 30;
/// Bytes per stored event of an exact run (`size_of::<Event>()`).
pub const EVENT_BYTES: u64 = std::mem::size_of::<Event>() as u64;
/// Bytes per event of the arrays the Python package makes of an exact run on first access:
/// `t` 8, `e` 16, `x` 16 (and the reference's `xd`, `vd` it is made from, 16), the kind and
/// mode codes 1 + 1, and their names as numpy strings of the longest name (4 bytes per
/// character: `slide_start` 44, `max_events` 40). The memory check of a run counts them.
pub const ARRAY_BYTES: u64 = 8 + 16 + 16 + 16 + 2 + 4 * 11 + 4 * 10;

/// Where a budget comes from (said in the refusal, so the user knows what to change).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The per-call argument `memory_budget=`.
    Argument,
    /// The environment variable [`ENV`].
    Environment,
    /// [`DEFAULT_FRACTION`] of this physical memory (bytes).
    Physical(u64),
    /// [`FALLBACK_BUDGET`]: the physical memory is unknown.
    Fallback,
}

/// A memory budget in bytes and where it comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Bytes a request may use at most.
    pub bytes: u64,
    /// Where the value comes from.
    pub source: Source,
}

impl fmt::Display for Budget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} bytes ({}", self.bytes, human(u128::from(self.bytes)))?;
        match self.source {
            Source::Argument => write!(f, ", from memory_budget=")?,
            Source::Environment => write!(f, ", from {ENV}")?,
            Source::Physical(p) => write!(
                f,
                ", {:.0}% of the physical memory of {}",
                DEFAULT_FRACTION * 100.0,
                human(u128::from(p))
            )?,
            Source::Fallback => write!(f, ", the default where the physical memory is unknown")?,
        }
        write!(f, "; set memory_budget= or {ENV} to change it)")
    }
}

/// `bytes` in binary units for a message: `"512 B"`, `"1.500 GiB"`.
pub fn human(bytes: u128) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = bytes as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.3} {}", UNITS[u])
    }
}

/// `MemTotal` of a `/proc/meminfo` text, in bytes.
pub fn parse_meminfo(text: &str) -> Option<u64> {
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let mut words = line["MemTotal:".len()..].split_whitespace();
    let value: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => value.checked_mul(1024),
        None => Some(value),
        Some(_) => None,
    }
}

/// This machine's physical memory in bytes: `MemTotal` of `/proc/meminfo` (read once per
/// process); `None` where it cannot be read (non-Linux systems).
pub fn physical_memory() -> Option<u64> {
    static PHYSICAL: OnceLock<Option<u64>> = OnceLock::new();
    *PHYSICAL.get_or_init(|| {
        std::fs::read_to_string("/proc/meminfo")
            .ok()
            .as_deref()
            .and_then(parse_meminfo)
    })
}

/// A size written as bytes, with a binary suffix (`k`, `M`, `G`, `T`; `B` or `iB` may
/// follow), or as a percentage of `physical` (`"25%"`).
///
/// # Errors
/// Not such a size, not > 0, a percentage above 100%, or a percentage with the physical memory
/// unknown; naming `name`.
pub fn parse_size(name: &str, text: &str, physical: Option<u64>) -> Result<u64, CoreError> {
    let bad = |why: &str| {
        CoreError::request(
            name,
            format!(
                "{why}: got {text:?}; expected bytes, a size such as 512M or 1.5G (k, M, G, T \
                 are powers of 1024), or a percentage of the physical memory such as 25%"
            ),
        )
    };
    let s = text.trim();
    let (number, scale) = if let Some(p) = s.strip_suffix('%') {
        let Some(phys) = physical else {
            return Err(bad(
                "a percentage needs the physical memory, which is unknown here",
            ));
        };
        let share: f64 = p.trim().parse().map_err(|_| bad("not a size"))?;
        if share > 100.0 {
            return Err(bad(
                "a percentage of the physical memory must be at most 100%",
            ));
        }
        (p, phys as f64 / 100.0)
    } else {
        let s = s
            .strip_suffix("iB")
            .or_else(|| s.strip_suffix('B'))
            .unwrap_or(s);
        let (num, shift) = match s.chars().last() {
            Some('k' | 'K') => (&s[..s.len() - 1], 10),
            Some('m' | 'M') => (&s[..s.len() - 1], 20),
            Some('g' | 'G') => (&s[..s.len() - 1], 30),
            Some('t' | 'T') => (&s[..s.len() - 1], 40),
            _ => (s, 0),
        };
        (
            num,
            f64::from(1u32 << (shift / 2)) * f64::from(1u32 << (shift - shift / 2)),
        )
    };
    let v: f64 = number.trim().parse().map_err(|_| bad("not a size"))?;
    let bytes = v * scale;
    if !(bytes.is_finite() && bytes >= 1.0) {
        return Err(bad("must be at least 1 byte"));
    }
    if bytes >= u64::MAX as f64 {
        return Ok(u64::MAX);
    }
    Ok(bytes as u64)
}

impl Budget {
    /// A budget of `bytes` given per call.
    ///
    /// # Errors
    /// `bytes == 0`.
    pub fn argument(bytes: u64) -> Result<Self, CoreError> {
        if bytes == 0 {
            return Err(CoreError::request(
                "memory_budget",
                "must be at least 1 byte, got 0",
            ));
        }
        Ok(Self {
            bytes,
            source: Source::Argument,
        })
    }

    /// A budget given per call as text (see [`parse_size`]).
    ///
    /// # Errors
    /// As [`parse_size`], naming `memory_budget`.
    pub fn argument_text(text: &str) -> Result<Self, CoreError> {
        Ok(Self {
            bytes: parse_size("memory_budget", text, physical_memory())?,
            source: Source::Argument,
        })
    }

    /// The budget without a per-call value: [`ENV`] (`env`, its value if set), else the
    /// default from `physical` (see the module documentation).
    ///
    /// # Errors
    /// A value of [`ENV`] that is not a size, naming the variable.
    pub fn from_env_value(env: Option<&str>, physical: Option<u64>) -> Result<Self, CoreError> {
        if let Some(text) = env.filter(|t| !t.trim().is_empty()) {
            return Ok(Self {
                bytes: parse_size(ENV, text, physical)?,
                source: Source::Environment,
            });
        }
        Ok(match physical {
            Some(p) => Self {
                bytes: ((p as f64 * DEFAULT_FRACTION) as u64).max(1),
                source: Source::Physical(p),
            },
            None => Self {
                bytes: FALLBACK_BUDGET,
                source: Source::Fallback,
            },
        })
    }

    /// The budget of a call: `per_call` if given, else as [`Budget::from_env_value`] with
    /// this process's environment and physical memory.
    ///
    /// # Errors
    /// As [`Budget::from_env_value`].
    pub fn resolve(per_call: Option<Budget>) -> Result<Self, CoreError> {
        if let Some(b) = per_call {
            return Ok(b);
        }
        // Read on every call (a changed environment takes effect); a value that is not UTF-8
        // counts as unset.
        let env = std::env::var_os(ENV);
        Self::from_env_value(
            env.as_deref().and_then(std::ffi::OsStr::to_str),
            physical_memory(),
        )
    }

    /// Checks that `count` items of `bytes_per_item` bytes each (`what`: e.g. "a 6000 x 6000
    /// grid") fit in the budget; returns the bytes needed. `what` is formatted only for the
    /// error (a call that fits costs no allocation).
    ///
    /// # Errors
    /// Above the budget: names `name` (the argument that sets `count`), the bytes needed (as
    /// `count x bytes_per_item`) and the budget.
    pub fn check(
        &self,
        name: &str,
        what: impl std::fmt::Display,
        count: u128,
        bytes_per_item: u64,
    ) -> Result<u128, CoreError> {
        let need = count.saturating_mul(u128::from(bytes_per_item));
        if need > u128::from(self.bytes) {
            return Err(CoreError::over_budget(
                name,
                format!(
                    "{what} needs {need} bytes ({}: {count} x {bytes_per_item} bytes), more \
                     than the memory budget of {self}",
                    human(need)
                ),
                need,
                self.bytes,
            ));
        }
        Ok(need)
    }
}

/// Checks the worst-case memory of an exact run of up to `max_events` events after its start
/// and of the arrays made of it on access (the start and the terminal event included:
/// `(max_events + 2) x (EVENT_BYTES + ARRAY_BYTES)`).
///
/// # Errors
/// Above the budget, naming `max_events`.
pub fn check_events(max_events: u64, budget: &Budget) -> Result<u128, CoreError> {
    budget.check(
        "max_events",
        format_args!(
            "a run of up to max_events = {max_events} events ({EVENT_BYTES} bytes stored and \
             {ARRAY_BYTES} for its arrays per event)"
        ),
        u128::from(max_events) + 2,
        EVENT_BYTES + ARRAY_BYTES,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_bytes_are_the_widest_names() {
        use crate::mode::{EventKind, Mode};
        let widest = |names: &mut dyn Iterator<Item = &str>| names.map(str::len).max().unwrap();
        let kinds = widest(&mut EventKind::ALL.iter().map(|k| k.name()));
        let modes = widest(&mut Mode::ALL.iter().map(|m| m.name()));
        assert_eq!(ARRAY_BYTES, 58 + 4 * (kinds + modes) as u64);
    }

    #[test]
    fn meminfo_and_sizes() {
        let text = "MemTotal:       16310644 kB\nMemFree:         1000 kB\n";
        assert_eq!(parse_meminfo(text), Some(16_310_644 * 1024));
        assert_eq!(parse_meminfo("MemFree: 1 kB"), None);
        let p = Some(1000);
        assert_eq!(parse_size("m", "12345", p).unwrap(), 12345);
        assert_eq!(parse_size("m", "64k", p).unwrap(), 65536);
        assert_eq!(parse_size("m", "512MiB", p).unwrap(), 512 << 20);
        assert_eq!(parse_size("m", "1.5G", p).unwrap(), 3 << 29);
        assert_eq!(parse_size("m", " 2TB ", p).unwrap(), 2 << 40);
        assert_eq!(parse_size("m", "25%", p).unwrap(), 250);
        for bad in ["", "abc", "-5", "0", "1X", "nan"] {
            let e = parse_size("m", bad, p).unwrap_err().to_string();
            assert!(e.starts_with("invalid input m:"), "{e}");
        }
        assert!(parse_size("m", "25%", None).is_err());
        assert_eq!(parse_size("m", "100%", p).unwrap(), 1000);
        for bad in ["150%", "100.5%", "abc%", "1e400%"] {
            let e = parse_size("m", bad, p).unwrap_err().to_string();
            assert!(
                e.contains("at most 100%") || e.contains("not a size"),
                "{e}"
            );
        }
        assert!(
            parse_size("m", "150%", p)
                .unwrap_err()
                .rule()
                .contains("at most 100%")
        );
        assert_eq!(parse_size("m", "1e30", p).unwrap(), u64::MAX);
    }

    #[test]
    fn budget_priority_and_default() {
        let phys = Some(8 << 30);
        let d = Budget::from_env_value(None, phys).unwrap();
        assert_eq!(d.bytes, 4 << 30);
        assert_eq!(d.source, Source::Physical(8 << 30));
        let e = Budget::from_env_value(Some("1G"), phys).unwrap();
        assert_eq!((e.bytes, e.source), (1 << 30, Source::Environment));
        assert_eq!(Budget::from_env_value(Some("  "), phys).unwrap(), d);
        let f = Budget::from_env_value(None, None).unwrap();
        assert_eq!((f.bytes, f.source), (FALLBACK_BUDGET, Source::Fallback));
        let err = Budget::from_env_value(Some("lots"), phys).unwrap_err();
        assert!(err.to_string().contains(ENV), "{err}");
        let a = Budget::argument(100).unwrap();
        assert_eq!(Budget::resolve(Some(a)).unwrap(), a);
        assert!(Budget::argument(0).is_err());
        assert_eq!(Budget::argument_text("2k").unwrap().bytes, 2048);
    }

    #[test]
    fn refusals_name_argument_bytes_and_budget() {
        let b = Budget::argument(1000).unwrap();
        assert_eq!(b.check("n", "a sweep", 10, 100).unwrap(), 1000);
        let e = b.check("n", "a sweep of 11 samples", 11, 100).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("invalid input n: a sweep of 11 samples needs 1100 bytes"));
        assert!(msg.contains("11 x 100 bytes"), "{msg}");
        assert!(msg.contains("memory budget of 1000 bytes"), "{msg}");
        assert!(msg.contains("from memory_budget="), "{msg}");
        // 2**63 events: the product overflows u64, and is refused, not wrapped.
        let big = Budget::argument(u64::MAX).unwrap();
        let e = check_events(1 << 63, &big).unwrap_err().to_string();
        assert!(e.starts_with("invalid input max_events:"), "{e}");
        assert!(
            e.contains(&format!(
                "{} bytes",
                u128::from((1u64 << 63) + 2) * u128::from(EVENT_BYTES + ARRAY_BYTES)
            )),
            "{e}"
        );
        assert_eq!(EVENT_BYTES, 32);
        check_events(
            crate::DEFAULT_MAX_EVENTS,
            &Budget::argument(1 << 30).unwrap(),
        )
        .unwrap();
    }
}
