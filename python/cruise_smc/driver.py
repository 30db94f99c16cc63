"""The one sweep driver of the exact and the digital engines.

A sweep of ``n`` samples is cut into chunks of ``chunk_size`` consecutive indices; chunk
``[start, stop)`` is a pure function ``task(sampler, options, start, stop)`` of the engine
(its *chunk function*: :func:`cruise_smc.montecarlo.run_chunk`,
:func:`cruise_smc.digital.run_chunk`), so a sweep's result depends neither on the order the
chunks finish in nor on threads or the cluster. The engine supplies that function and a
:class:`ChunkStore` (where finished chunks go); the driver does the rest, the same way for
both engines:

- the chunk plan (:func:`plan`) and which chunks still have rows to run (a resumed sweep
  runs only those);
- the check that a sweep resumed is the same sweep (:func:`check_resume`);
- the loop, here (in index order) or on Dask (``client``; results placed by chunk index, in
  whatever order they complete);
- the progress bar (``tqdm.auto``: a terminal or a notebook), in samples, each counted once
  (a resumed sweep starts at what it had, a chunk re-run counts only its new rows);
- precision targets (:mod:`cruise_smc.precision`): at the scheduled looks (after ``K``
  chunks, the first ``K`` all complete) the engine's ``check(K)`` says whether to stop; the
  chunks between two looks are run as one wave (here or on the cluster, in any order), and
  the next wave starts only after its look, so no chunk beyond the stopping look runs and
  the result holds exactly chunks ``0..K-1`` (a resumed sweep's chunks beyond it are left
  out of the result, and kept on disk by a durable store);
- a chunk function in stages (:class:`Staged`: draw the inputs, run the engine, reduce its
  rows) is run here as a pipeline: a helper thread reduces a chunk and draws the next one's
  inputs while the engine works (the engine releases the GIL), so both cores stay busy; the
  store still receives the chunks in order, on the calling thread;
- Ctrl-C: a chunk cut short by it returns the rows that ran and the loop stops; a Ctrl-C
  between two chunks stops it too (on Dask the outstanding futures are cancelled). What ran
  stays in the store, the rest is "not run": nothing is reported as done that did not run.
  :func:`sigterm_as_interrupt` makes SIGTERM stop a sweep the same way (the command line
  uses it).
"""

from __future__ import annotations

import bisect
import contextlib
import dataclasses
import signal
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Protocol

from .errors import InvalidInputError

#: The chunks a local pipeline (:class:`Staged`) holds at once at most: one whose inputs are
#: drawn ahead, one in the engine, one being reduced.
IN_FLIGHT = 3
#: A chunk function: ``task(sampler, options, start, stop)`` -> the chunk's columns.
Task = Callable[[Any, Any, int, int], dict[str, Any]]


@dataclasses.dataclass(frozen=True)
class Staged:
    """A chunk function in three stages: ``prepare(sampler, start, stop)`` draws the chunk's
    inputs, ``engine(sampler, options, start, stop, inputs)`` runs its samples (it raises
    ``KeyboardInterrupt`` rather than return a chunk Ctrl-C cut short), ``reduce(part,
    start, stop)`` turns its columns into what the store keeps. Called, it runs the three
    (so it is a :data:`Task`, e.g. on a Dask worker); :func:`run`'s local loop pipelines
    them (see the module documentation). The stages are pure functions of their arguments,
    so the pipeline changes no result."""

    prepare: Callable[[Any, int, int], Any]
    engine: Callable[[Any, Any, int, int, Any], dict[str, Any]]
    reduce: Callable[[dict[str, Any], int, int], dict[str, Any]]

    def __call__(self, sampler: Any, options: Any, start: int, stop: int) -> dict[str, Any]:
        inputs = self.prepare(sampler, start, stop)
        return self.reduce(self.engine(sampler, options, start, stop, inputs), start, stop)


class ChunkStore(Protocol):
    """Where the finished chunks of a sweep go."""

    def done(self, start: int, stop: int) -> int:
        """How many of the samples ``start..stop`` are complete."""
        ...

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        """Keep the chunk ``start..stop`` (its columns ``part``, some rows perhaps "not run"
        after a Ctrl-C inside it); whether every row of it ran."""
        ...

    def discard(self, start: int, stop: int) -> None:
        """Leave the samples ``start..stop`` out of the result (they become "not run"): chunks
        done beyond the look a sweep stopped at, which only an earlier call can have made (no
        chunk beyond the stopping look runs). A durable store keeps them on disk: a stop
        never deletes finished work."""
        ...


def plan(n: int, chunk_size: int) -> list[tuple[int, int]]:
    """The chunks ``(start, stop)`` of a sweep of ``n`` samples, ``chunk_size`` each (the
    last one shorter)."""
    return [(s, min(n, s + chunk_size)) for s in range(0, n, chunk_size)]


def check_resume(
    resume: Any, kind: type[Any], sampler: Any, options: Any, what: str = "stopping rules"
) -> None:
    """Refuse to resume another sweep: ``resume`` must be a ``kind`` (the engine's result
    class) of the same sampler (spec, seed, n, method) and the same options, named ``what``
    in the error (``threads`` may differ: results do not depend on it).

    Raises
    ------
    TypeError
        ``resume`` is not a ``kind``.
    InvalidInputError
        (a ``ValueError``, named ``resume``) another sampler or other options.
    """
    if not isinstance(resume, kind):
        raise TypeError(f"resume must be a {kind.__name__}, got {type(resume).__name__}")
    if resume.sampler != sampler:
        raise InvalidInputError(
            "resume",
            "the previous sweep has another spec, n, seed or method "
            f"({resume.sampler} vs {sampler}); pass the same arguments to resume it",
        )
    mine = dataclasses.replace(options, threads=None)
    theirs = dataclasses.replace(resume.options, threads=None)
    if mine != theirs:
        raise InvalidInputError(
            "resume", f"the previous sweep has other {what} ({theirs} vs {mine})"
        )
    if resume.completed.shape != (sampler.n,):
        raise InvalidInputError(
            "resume", f"completed has shape {resume.completed.shape}, not ({sampler.n},)"
        )


def run(
    task: Task,
    sampler: Any,
    options: Any,
    store: ChunkStore,
    chunks: list[tuple[int, int]],
    *,
    client: Any = None,
    progress: str | None = None,
    looks: tuple[int, ...] = (),
    check: Callable[[int], bool] | None = None,
) -> int | None:
    """Run every chunk of ``chunks`` with rows not yet complete in ``store``, here (in
    order) or on the Dask ``client``, handing each result to ``store``; ``progress`` is the
    label of a progress bar (``None``: no bar). With ``looks`` (increasing chunk counts) and
    ``check``: once the first ``K`` chunks of a look are complete, ``check(K)`` says whether
    the sweep is done; the looks are taken in order, each once.

    Returns the look ``K`` the sweep stopped at (``store`` then holds exactly chunks
    ``0..K-1``: finished chunks beyond are discarded), or ``None`` when every chunk ran or
    at the first Ctrl-C (inside a chunk, or between two): what ran is in ``store``."""
    pending = list(looks) if check is not None else []
    complete = [0]  # the number of leading chunks complete (a complete chunk stays complete)

    def prefix() -> int:
        """The number of leading chunks complete, counted on from the last call."""
        k = complete[0]
        while k < len(chunks) and store.done(*chunks[k]) == chunks[k][1] - chunks[k][0]:
            k += 1
        complete[0] = k
        return k

    def stop_at() -> int | None:
        """The first pending look that is complete and met (pending looks passed are
        dropped), if any."""
        assert check is not None or not pending
        ready = prefix()
        while pending and pending[0] <= ready:
            k = pending.pop(0)
            if check is not None and check(k):
                return k
        return None

    def finish(k: int) -> int:
        for s, e in chunks[k:]:
            if store.done(s, e):
                store.discard(s, e)
        return k

    if pending and (k := stop_at()) is not None:  # a resumed sweep already met its targets
        return finish(k)
    todo = [(s, e) for s, e in chunks if store.done(s, e) < e - s]
    n = chunks[-1][1] if chunks else 0
    bar = None
    if progress is not None:
        from tqdm.auto import tqdm

        done = sum(store.done(s, e) for s, e in chunks)
        bar = tqdm(total=n, initial=done, unit="sample", unit_scale=True, desc=progress)

    def keep(s: int, e: int, part: dict[str, Any]) -> bool:
        before = store.done(s, e)
        whole = store.put(s, e, part)
        if bar is not None:
            bar.update(store.done(s, e) - before)
        return whole

    try:
        for wave in _waves(todo, chunks, pending):
            if client is None:
                if not _local_wave(task, sampler, options, wave, store, keep):
                    return None  # Ctrl-C inside a chunk: it returned what ran
                # A look is complete only once its wave is (waves end at the looks).
                if pending and (k := stop_at()) is not None:
                    return finish(k)
                continue
            from .distributed import map_chunks

            # closing(): a Ctrl-C in the loop, or a look that stops the sweep, closes the
            # generator, which cancels the outstanding futures.
            with contextlib.closing(map_chunks(client, sampler, options, wave, task=task)) as parts:
                for j, part in parts:
                    keep(*wave[j], part)
                    if pending and (k := stop_at()) is not None:
                        return finish(k)
    except KeyboardInterrupt:  # between two chunks
        pass
    finally:
        if bar is not None:
            bar.close()
    return None


def _local_wave(
    task: Task,
    sampler: Any,
    options: Any,
    wave: list[tuple[int, int]],
    store: ChunkStore,
    keep: Callable[[int, int, dict[str, Any]], bool],
) -> bool:
    """Run the chunks of ``wave`` here, in order, each handed to ``keep``; whether each ran
    whole (``False``: one came back cut short by Ctrl-C, and the loop stopped there).

    A :class:`Staged` task is pipelined: while the engine runs chunk ``i`` (on the calling
    thread, which serves Ctrl-C), one helper thread reduces chunk ``i - 1`` and draws the
    inputs of chunk ``i + 1``, so at most three chunks are in flight. No chunk of the wave
    starts once one is cut short. When the loop stops early (Ctrl-C, or an error), every
    chunk whose engine finished and whose reduction succeeds is kept first, in order, before
    the interrupt or the error goes on; the inputs drawn ahead are dropped."""
    if not isinstance(task, Staged):  # all() stops at the first chunk cut short
        return all(keep(s, e, task(sampler, options, s, e)) for s, e in wave)
    reducing: list[tuple[int, int, Future[dict[str, Any]]]] = []  # in chunk order
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cruise-smc-stages")

    def keep_first() -> bool:
        s, e, fut = reducing[0]
        whole = keep(s, e, fut.result())
        reducing.pop(0)
        return whole

    try:
        drawn: Future[Any] | None = pool.submit(task.prepare, sampler, *wave[0])
        for i, (s, e) in enumerate(wave):
            assert drawn is not None
            inputs = drawn.result()
            drawn = pool.submit(task.prepare, sampler, *wave[i + 1]) if i + 1 < len(wave) else None
            part = task.engine(sampler, options, s, e, inputs)
            reducing.append((s, e, pool.submit(task.reduce, part, s, e)))
            while len(reducing) > 1:  # the previous chunk, reduced meanwhile
                if not keep_first():
                    return False
        return keep_first()
    except BaseException:
        # Keep what ran whole (its reduction succeeded) before the interrupt or error goes on.
        # What goes wrong meanwhile (a second Ctrl-C, the store's own error) stops the salvage;
        # the first interrupt or error is the one raised.
        with contextlib.suppress(Exception, KeyboardInterrupt):
            for s, e, fut in list(reducing):
                if store.done(s, e) == e - s:
                    continue  # kept just before the interrupt
                if fut.exception() is not None:
                    break
                keep(s, e, fut.result())
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _waves(
    todo: list[tuple[int, int]], chunks: list[tuple[int, int]], looks: list[int]
) -> list[list[tuple[int, int]]]:
    """The chunks ``todo`` cut at the ``looks`` (chunk counts): the chunks before the first
    look, then those before the next, ...; one wave without looks. A wave is submitted only
    once the look before it did not stop the sweep, so no chunk beyond the stopping look
    runs (on a cluster too) and a look waits only for its own chunks."""
    index = {s: i for i, (s, _) in enumerate(chunks)}
    waves: list[list[tuple[int, int]]] = [[] for _ in range(len(looks) + 1)]
    for c in todo:
        waves[bisect.bisect_right(looks, index[c[0]])].append(c)
    return [w for w in waves if w]


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM stops the process's work as Ctrl-C does (it raises
    ``KeyboardInterrupt`` in the main thread, which the core's guard and the driver treat as
    an interruption: what ran is kept). A no-op outside the main thread, where signal
    handlers cannot be set."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
