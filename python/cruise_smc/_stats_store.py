"""The store of a statistics-only sweep (:mod:`cruise_smc.sweepstats`): the chunks' statistics
merged in chunk order, and the journal that makes each finished chunk durable."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._atomic import atomic_write
from .errors import InvalidInputError

if TYPE_CHECKING:
    from .sweepstats import StatsSpec

#: Format of a journal's header.
JOURNAL_FORMAT = "cruise_smc.sweepstats/1"


def _describe(value: Any) -> str:
    """A stable description of a spec entry (a constant, a distribution of this package, a
    scipy frozen distribution)."""
    if dataclasses.is_dataclass(value) or isinstance(value, int | float | str):
        return repr(value)
    dist = getattr(value, "dist", None)
    if dist is not None and hasattr(value, "args"):
        return f"{getattr(dist, 'name', type(dist).__name__)}{value.args}{value.kwds}"
    return f"{type(value).__name__}{getattr(value, '__dict__', '')}"


def header(sampler: Any, options: Any, spec: StatsSpec, chunk_size: int) -> dict[str, Any]:
    """The header of a sweep's journal: what a resumed sweep must share with it."""
    return {
        "format": JOURNAL_FORMAT,
        "engine": spec.engine,
        "spec": {k: _describe(sampler.spec[k]) for k in sorted(sampler.spec)},
        "seed": sampler.seed,
        "method": sampler.method,
        "n": sampler.n,
        "chunk_size": chunk_size,
        "options": repr(dataclasses.replace(options, threads=None)),
        "within": [[m, list(ts)] for m, ts in spec.within],
        "maps": [repr(m) for m in spec.maps],
        "relative_accuracy": spec.accuracy,
    }


_CHUNK_FILE = re.compile(r"chunk-(\d+)\.json")


class StatsStore:
    """The store of a statistics-only sweep (a :class:`~cruise_smc.driver.ChunkStore`): the
    statistics of the chunks merged so far in chunk order, the chunks that finished early
    (waiting for those before them), the starts of the chunks done, and the journal folder
    (``None``: none) each finished chunk is written to before it counts as done.

    With ``hold`` (a sweep with precision targets) the chunks are merged only up to the look
    asked for (:meth:`merged_to`), so that the statistics of a look are those of exactly its
    chunks and the chunks beyond the look the sweep stops at can be discarded."""

    def __init__(
        self,
        chunks: list[tuple[int, int]],
        journal: Path | None,
        head: dict[str, Any] | None,
        hold: bool = False,
    ) -> None:
        self.chunks = chunks
        self.journal = journal
        self.finished: dict[int, int] = {}  # start -> stop of the chunks done
        self.waiting: dict[int, dict[str, Any]] = {}  # index -> stats, finished early
        self.merged: dict[str, Any] | None = None
        self.next = 0  # index of the next chunk to merge
        self.horizon: int | None = 0 if hold else None  # merge only chunks below it
        self._index = {s: i for i, (s, _) in enumerate(chunks)}
        if journal is not None and head is not None:
            self._open(journal, head)

    def _open(self, folder: Path, head: dict[str, Any]) -> None:
        path = folder / "header.json"
        if path.exists():
            try:
                theirs = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise InvalidInputError(
                    "journal", f"{path} is not a journal header ({exc})"
                ) from None
            for key in head.keys() | theirs.keys():
                if head.get(key) != theirs.get(key):
                    raise InvalidInputError(
                        "journal",
                        f"{folder} is the journal of another sweep: its {key} is "
                        f"{theirs.get(key)!r}, this sweep's is {head.get(key)!r}",
                    )
            for f in sorted(folder.iterdir()):
                hit = _CHUNK_FILE.fullmatch(f.name)
                if hit is None:
                    continue
                rec = json.loads(f.read_text())
                s, e = rec["start"], rec["stop"]
                if self._index.get(s) is None or self.chunks[self._index[s]][1] != e:
                    raise InvalidInputError(
                        "journal", f"{f} holds samples {s}..{e}, not a chunk of this sweep"
                    )
                self._keep(s, e, rec["stats"])
        else:
            try:
                folder.mkdir(parents=True, exist_ok=True)
                atomic_write(path, lambda tmp: tmp.write_text(json.dumps(head, indent=1)))
            except OSError as exc:
                raise InvalidInputError(
                    "journal", f"cannot write the journal {folder} ({exc})"
                ) from None

    def _keep(self, start: int, stop: int, stats: dict[str, Any]) -> None:
        # The chunk counts as done only once its statistics are held: a Ctrl-C in between
        # leaves it "not done" (kept again, never merged twice: merging moves past it).
        self.waiting.setdefault(self._index[start], stats)
        self._merge()
        self.finished[start] = stop

    def _merge(self) -> None:
        from .sweepstats import merge

        while self.next in self.waiting and (self.horizon is None or self.next < self.horizon):
            merged = merge(self.merged, self.waiting[self.next])
            # One step (no signal lands between two plain stores), then the bookkeeping.
            self.merged, self.next = merged, self.next + 1
            del self.waiting[self.next - 1]

    def merged_to(self, k: int) -> dict[str, Any] | None:
        """The statistics of exactly the first ``k`` chunks (all done, ``k`` at least the
        chunks merged so far); chunks beyond stay unmerged until a later look asks."""
        self.horizon = k
        self._merge()
        assert self.next == k, (self.next, k)
        return self.merged

    def done(self, start: int, stop: int) -> int:
        return stop - start if self.finished.get(start) == stop else 0

    def put(self, start: int, stop: int, part: dict[str, Any]) -> bool:
        stats = part["stats"]
        if stats is None:
            return False  # cut short by Ctrl-C: dropped, run again on resume
        if self.journal is not None:
            rec = {"start": start, "stop": stop, "stats": stats}
            atomic_write(
                self.journal / f"chunk-{start:012d}.json",
                lambda tmp: tmp.write_text(json.dumps(rec)),
            )
        self._keep(start, stop, stats)
        return True

    def discard(self, start: int, stop: int) -> None:
        """Leave the chunk ``start..stop`` out of the statistics if it is not merged yet; its
        journal record stays (a later call without targets merges it). The driver discards
        only the chunks beyond the look a sweep with precision targets stopped at, which a
        store that holds them does not merge.

        Raises
        ------
        RuntimeError
            The chunk is already merged into the statistics.
        """
        i = self._index[start]
        if i < self.next:
            raise RuntimeError(f"samples {start}..{stop} are merged into the statistics")
        self.finished.pop(start, None)
        self.waiting.pop(i, None)

    def result(self) -> dict[str, Any] | None:
        """Every chunk done, merged in chunk order (those after a chunk not done included)."""
        from .sweepstats import merge

        out = self.merged
        for i in sorted(self.waiting):
            out = merge(out, self.waiting[i])
        return out
