"""Scale-out of sweeps on Dask (``pip install 'cruise_smc[dask]'``).

Each chunk is one task, a pure function of ``(sampler, options, start, stop)``, so the result
is bit-identical to the local run whatever the cluster does. A worker that dies mid-chunk
loses only that task: the scheduler reruns it elsewhere (up to
``distributed.scheduler.allowed-failures`` times), and results are placed by chunk index, so a
rerun can neither lose nor double-count samples. Each task runs on one thread unless the
sweep asks for more (Dask already runs one task per worker thread).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Generator
from typing import Any

from .montecarlo import Sampler, run_chunk


def connect(client: Any) -> tuple[Any, bool]:
    """``(client, owned)``: the given ``distributed.Client``, or a new one (owned, to be
    closed by the caller, not made the default) for a scheduler address.

    Raises
    ------
    ImportError
        The dask extra is not installed.
    TypeError
        ``client`` is neither a Client nor an address string.
    """
    try:
        from distributed import Client
    except ImportError as exc:
        raise ImportError(
            "running a sweep on Dask needs the dask extra: pip install 'cruise_smc[dask]'"
        ) from exc
    if isinstance(client, str):
        return Client(client, set_as_default=False), True
    if not isinstance(client, Client):
        raise TypeError(
            f"client must be a dask.distributed.Client or an address, got {type(client).__name__}"
        )
    return client, False


def map_chunks(
    client: Any,
    sampler: Sampler,
    options: Any,
    chunks: list[tuple[int, int]],
    task: Callable[[Sampler, Any, int, int], dict[str, Any]] = run_chunk,
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """Run every chunk as a Dask task ``task(sampler, options, start, stop)`` (default the
    batch sweep's :func:`run_chunk`; ``options`` is its :class:`SweepOptions` or any dataclass
    with a ``threads`` field) on ``client`` (a Client or an address); yield
    ``(chunk_index, result)`` as they complete. Closing the generator (or an exception in
    it, e.g. a Ctrl-C while waiting) cancels the outstanding futures; a client made from an
    address is closed at the end."""
    from distributed import as_completed

    cl, owned = connect(client)
    if options.threads is None:
        options = dataclasses.replace(options, threads=1)
    try:
        futures = {
            cl.submit(task, sampler, options, s, e, pure=False, retries=2): i
            for i, (s, e) in enumerate(chunks)
        }
        try:
            # The loop of our own client: with only an address there is no default client.
            for fut in as_completed(futures, loop=cl.loop):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()
    finally:
        if owned:
            cl.close()
