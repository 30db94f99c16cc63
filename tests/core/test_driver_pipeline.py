"""The driver's local pipeline of a two-stage chunk function (:class:`cruise_smc.driver.Staged`).

A chunk's reduction runs in a helper thread while the engine runs the next chunk; the store
still receives the chunks in order, on the calling thread, and the result is the one a serial
run gives. A Ctrl-C in the engine keeps the chunk being reduced (it ran whole) and starts no
further chunk; a look that stops the sweep is taken only after its wave, so no chunk beyond it
runs.
"""

from __future__ import annotations

import threading
from typing import Any

import pytest

from cruise_smc import driver


class Store:
    """A :class:`cruise_smc.driver.ChunkStore` in memory that records what it was given."""

    def __init__(self) -> None:
        self.parts: dict[tuple[int, int], Any] = {}
        self.order: list[tuple[int, int]] = []
        self.threads: set[int] = set()

    def done(self, start: int, stop: int) -> int:
        return stop - start if (start, stop) in self.parts else 0

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        self.threads.add(threading.get_ident())
        self.parts[(start, stop)] = part
        self.order.append((start, stop))
        return True

    def discard(self, start: int, stop: int) -> None:
        self.parts.pop((start, stop), None)


class Recorder:
    """The stages of a Staged task that record the threads and the order they ran in."""

    def __init__(self, interrupt_at: int | None = None) -> None:
        self.events: list[tuple[str, int]] = []
        self.reduce_threads: set[int] = set()
        self.interrupt_at = interrupt_at
        self.lock = threading.Lock()

    def prepare(self, sampler: Any, start: int, stop: int) -> list[int]:
        with self.lock:
            self.events.append(("prepare", start))
        return list(range(start, stop))

    def engine(
        self, sampler: Any, options: Any, start: int, stop: int, inputs: list[int]
    ) -> dict[str, Any]:
        assert inputs == list(range(start, stop))
        with self.lock:
            self.events.append(("engine", start))
        if start == self.interrupt_at:
            raise KeyboardInterrupt
        return {"rows": list(range(start, stop))}

    def reduce(self, part: dict[str, Any], start: int, stop: int) -> dict[str, Any]:
        self.reduce_threads.add(threading.get_ident())
        with self.lock:
            self.events.append(("reduce", start))
        return {"sum": sum(part["rows"])}


def test_the_pipeline_gives_the_serial_result_in_chunk_order() -> None:
    chunks = driver.plan(100, 10)
    rec, store = Recorder(), Store()
    task = driver.Staged(rec.prepare, rec.engine, rec.reduce)
    assert driver.run(task, None, None, store, chunks) is None
    # The reductions ran in a helper thread; the store was fed on this thread only.
    assert store.threads == {threading.get_ident()}
    assert threading.get_ident() not in rec.reduce_threads
    assert store.order == chunks
    assert store.parts == {c: task(None, None, *c) for c in chunks}


def test_a_reduction_runs_while_the_next_chunk_is_in_the_engine() -> None:
    """Chunk i's reduction waits for chunk i+1's engine to start: a serial loop would wait
    for ever (here: fail after the timeout), the pipeline does not."""
    started = {s: threading.Event() for s in range(0, 40, 10)}

    def draw(sampler: Any, start: int, stop: int) -> None:
        return None

    def engine(sampler: Any, options: Any, start: int, stop: int, inputs: Any) -> dict[str, Any]:
        started[start].set()
        return {"start": start}

    def reduce(part: dict[str, Any], start: int, stop: int) -> dict[str, Any]:
        if start + 10 in started and not started[start + 10].wait(timeout=20):
            raise AssertionError(f"chunk {start} was reduced before chunk {start + 10} started")
        return part

    store = Store()
    driver.run(driver.Staged(draw, engine, reduce), None, None, store, driver.plan(40, 10))
    assert store.order == driver.plan(40, 10)


def test_ctrl_c_in_the_engine_keeps_the_chunk_being_reduced_and_starts_none() -> None:
    chunks = driver.plan(100, 10)
    rec, store = Recorder(interrupt_at=40), Store()
    task = driver.Staged(rec.prepare, rec.engine, rec.reduce)
    assert driver.run(task, None, None, store, chunks) is None
    # Chunks 0..3 ran whole and are kept (chunk 3 was being reduced at the interrupt).
    assert store.order == chunks[:4]
    assert [s for what, s in rec.events if what == "engine"] == [0, 10, 20, 30, 40]
    # The inputs are drawn at most one chunk ahead (those of chunk 50 are dropped).
    assert max(s for what, s in rec.events if what == "prepare") <= 50


def test_a_look_is_taken_after_its_wave_and_no_chunk_beyond_it_runs() -> None:
    chunks = driver.plan(100, 10)
    rec, store = Recorder(), Store()
    looks: list[int] = []

    def check(k: int) -> bool:
        looks.append(k)
        return k == 4

    stop = driver.run(
        driver.Staged(rec.prepare, rec.engine, rec.reduce),
        None,
        None,
        store,
        chunks,
        looks=(2, 4, 8),
        check=check,
    )
    assert stop == 4 and looks == [2, 4]
    assert store.order == chunks[:4]
    assert max(s for what, s in rec.events if what == "engine") == 30


def test_the_next_inputs_are_drawn_while_the_engine_runs() -> None:
    """Chunk i+1's inputs are drawn while chunk i is in the engine: the engine waits for it
    (a serial loop would fail after the timeout)."""
    drawn = {s: threading.Event() for s in range(0, 40, 10)}

    def draw(sampler: Any, start: int, stop: int) -> int:
        drawn[start].set()
        return start

    def engine(sampler: Any, options: Any, start: int, stop: int, inputs: Any) -> dict[str, Any]:
        if start + 10 in drawn and not drawn[start + 10].wait(timeout=20):
            raise AssertionError(f"chunk {start + 10} was not drawn while {start} ran")
        return {"inputs": inputs}

    store = Store()
    task = driver.Staged(draw, engine, lambda p, s, e: p)
    driver.run(task, None, None, store, driver.plan(40, 10))
    assert [store.parts[c]["inputs"] for c in driver.plan(40, 10)] == [0, 10, 20, 30]


def test_an_error_in_a_reduction_reaches_the_caller() -> None:
    def reduce(part: dict[str, Any], start: int, stop: int) -> dict[str, Any]:
        if start == 20:
            raise ZeroDivisionError("chunk 20")
        return part

    store = Store()
    with pytest.raises(ZeroDivisionError, match="chunk 20"):
        driver.run(
            driver.Staged(lambda *a: None, lambda *a: {"a": a[2]}, reduce),
            None,
            None,
            store,
            driver.plan(50, 10),
        )
    assert store.order == driver.plan(50, 10)[:2]


def test_an_error_in_a_later_stage_keeps_the_chunks_that_ran_whole() -> None:
    """Drawing chunk 40's inputs fails (while chunk 30 is in the engine): chunks 0..30 ran
    whole and are kept, chunk 30 (still being reduced at the error) too."""

    def draw(sampler: Any, start: int, stop: int) -> int:
        if start == 40:
            raise OSError("cannot draw chunk 40")
        return start

    store = Store()
    task = driver.Staged(draw, lambda *a: {"i": a[4]}, lambda p, s, e: p)
    with pytest.raises(OSError, match="chunk 40"):
        driver.run(task, None, None, store, driver.plan(60, 10))
    assert store.order == driver.plan(60, 10)[:4]


def test_ctrl_c_while_waiting_for_a_reduction_keeps_both_chunks() -> None:
    """A Ctrl-C that lands while the calling thread waits for chunk i-1's reduction: chunk i
    (its engine done, its reduction queued) is kept too, after i-1."""
    store = Store()
    calls = {"n": 0}
    real = store.put

    def put(start: int, stop: int, part: dict[str, Any]) -> bool:
        calls["n"] += 1
        if calls["n"] == 2:  # the second chunk handed over: as if Ctrl-C hit just before
            raise KeyboardInterrupt
        return real(start, stop, part)

    store.put = put  # type: ignore[method-assign]
    task = driver.Staged(lambda *a: None, lambda *a: {"s": a[2]}, lambda p, s, e: p)
    assert driver.run(task, None, None, store, driver.plan(60, 10)) is None
    # Chunk 10's put was interrupted; the salvage keeps it and chunk 20 (its engine had run).
    assert store.order == [(0, 10), (10, 20), (20, 30)]
