//! The one guard around every long call into the core.
//!
//! [`guard`] runs the work as a job on rayon's global pool (borrowing the caller's data, as a
//! scoped thread would, without the cost of starting one) with the GIL released. The calling
//! thread waits on it in slices of [`POLL`] (10 ms), reattaching between slices to run
//! Python's signal handlers (`Python::check_signals`, which only acts on the main thread).
//! When a handler raises (Ctrl-C: `KeyboardInterrupt`), the guard sets the shared
//! [`Cancel`] token that the core's loops poll, waits for the worker to stop, and returns
//! the core's (partial) result together with the exception ([`Guarded`]). A panic in the
//! core never reaches Python as `pyo3_runtime.PanicException`: it becomes a `RuntimeError`
//! with the panic message.
//!
//! Each entry point decides in one place what an interruption means:
//! [`Guarded::or_raise`] (raise the handler's exception, e.g. `classify`) or
//! [`Guarded::partial`] (return what ran and `interrupted = true` on `KeyboardInterrupt`, e.g.
//! a batch).

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use smc_core::cancel::Cancel;
use std::any::Any;
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;

/// Time between two signal checks while the core works.
pub const POLL: Duration = Duration::from_millis(10);

/// The result of guarded work and, if a signal handler raised meanwhile, its exception (the
/// work was then cancelled: its result covers only what ran before the core saw the flag).
#[derive(Debug)]
pub struct Guarded<T> {
    /// What the work returned.
    pub value: T,
    /// The exception raised by a signal handler during the work.
    pub interrupt: Option<PyErr>,
}

impl<T> Guarded<T> {
    /// The value, or the handler's exception if the work was interrupted.
    ///
    /// # Errors
    /// The exception a signal handler raised during the work.
    pub fn or_raise(self) -> PyResult<T> {
        match self.interrupt {
            Some(err) => Err(err),
            None => Ok(self.value),
        }
    }

    /// `(value, interrupted)`: a `KeyboardInterrupt` becomes a partial result; any other
    /// exception a signal handler raised (e.g. `SystemExit`) is raised.
    ///
    /// # Errors
    /// A handler's exception other than `KeyboardInterrupt`.
    pub fn partial(self, py: Python<'_>) -> PyResult<(T, bool)> {
        match self.interrupt {
            None => Ok((self.value, false)),
            Some(err) if err.is_instance_of::<PyKeyboardInterrupt>(py) => Ok((self.value, true)),
            Some(err) => Err(err),
        }
    }
}

/// Sets `done` and wakes the waiter when dropped, so a panicking worker wakes it too.
struct Finished<'a>(&'a (Mutex<bool>, Condvar));

impl Drop for Finished<'_> {
    fn drop(&mut self) {
        let (done, cv) = self.0;
        *done.lock().unwrap_or_else(PoisonError::into_inner) = true;
        cv.notify_all();
    }
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_owned()
    }
}

/// Runs `work(&cancel)` with the GIL released, serving Python's signal handlers every
/// [`POLL`] meanwhile; see the module documentation.
///
/// `work` receives the cancellation token to pass to the core's loops (their `cancel` argument);
/// it is set when a signal handler raises.
///
/// # Errors
/// `RuntimeError` if the work panicked (the message says so and gives the panic's).
pub fn guard<T, F>(py: Python<'_>, work: F) -> PyResult<Guarded<T>>
where
    F: FnOnce(&Cancel) -> T + Send,
    T: Send,
{
    let cancel = Cancel::new();
    let state = (Mutex::new(false), Condvar::new());
    let slot: Mutex<Option<std::thread::Result<T>>> = Mutex::new(None);
    let mut interrupt: Option<PyErr> = None;
    // The body runs on this thread (it holds `py`); the job on a pool thread. The job's
    // panic is caught in it, so the scope itself never panics.
    rayon::in_place_scope(|s| {
        s.spawn(|_| {
            let _finished = Finished(&state);
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&cancel)));
            *slot.lock().unwrap_or_else(PoisonError::into_inner) = Some(r);
        });
        loop {
            let finished = py.detach(|| {
                let (done, cv) = &state;
                let guard = done.lock().unwrap_or_else(PoisonError::into_inner);
                let (guard, _) = cv
                    .wait_timeout_while(guard, POLL, |d| !*d)
                    .unwrap_or_else(PoisonError::into_inner);
                *guard
            });
            if finished {
                break;
            }
            if interrupt.is_none() {
                if let Err(err) = py.check_signals() {
                    cancel.cancel();
                    interrupt = Some(err);
                }
            }
        }
    });
    let joined = slot
        .into_inner()
        .unwrap_or_else(PoisonError::into_inner)
        .expect("the guarded job ran: the scope waits for it");
    let value = caught(joined).map_err(PyRuntimeError::new_err)?;
    Ok(Guarded { value, interrupt })
}

/// Runs a short, bounded slice of work inline with the GIL released, turning a panic into the
/// guard's `RuntimeError`. There is no signal service meanwhile, so the caller bounds the
/// slice (about a millisecond) and continues anything longer under [`guard`]: a short call
/// then pays no job hand-off at all.
///
/// # Errors
/// `RuntimeError` if the work panicked.
pub fn quick<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    let joined = py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)));
    caught(joined).map_err(PyRuntimeError::new_err)
}

/// Runs a very short, bounded slice of work (a few microseconds) with the GIL held, turning a
/// panic into the guard's `RuntimeError`: cheaper than [`quick`] for work shorter than
/// releasing and taking back the GIL.
///
/// # Errors
/// `RuntimeError` if the work panicked.
pub fn held<T>(work: impl FnOnce() -> T) -> PyResult<T> {
    let joined = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work));
    caught(joined).map_err(PyRuntimeError::new_err)
}

/// The worker's value, or the text of the `RuntimeError` that replaces its panic.
fn caught<T>(joined: std::thread::Result<T>) -> Result<T, String> {
    joined.map_err(|payload| {
        format!(
            "internal error in the Rust core (a panic): {}; please report it",
            panic_message(payload.as_ref())
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panicking_worker_becomes_a_message() {
        let joined =
            std::thread::scope(|s| s.spawn(|| -> u8 { panic!("row {} is broken", 7) }).join());
        let msg = caught(joined).unwrap_err();
        assert!(msg.contains("a panic): row 7 is broken;"), "{msg}");
        let joined = std::thread::scope(|s| s.spawn(|| std::panic::panic_any(3_i32)).join());
        assert!(caught::<()>(joined).unwrap_err().contains("(no message)"));
        assert_eq!(caught(Ok::<_, Box<dyn Any + Send>>(5)), Ok(5));
    }
}
