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

NEEDS_DASK = "running a sweep on Dask needs the dask extra: pip install 'cruise_smc[dask]'"
#: Seconds to wait for the scheduler of an address (distributed's own default is 30 s): a
#: wrong or unreachable address fails within about this time.
CONNECT_TIMEOUT = 5.0
#: Address schemes whose location is ``HOST:PORT``.
_HOST_PORT_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")


def check_address(address: str) -> None:
    """Check a scheduler address's form (``[SCHEME://]HOST:PORT``, e.g.
    ``tcp://127.0.0.1:8786``) without connecting.

    Raises
    ------
    ImportError
        The dask extra is not installed.
    ValueError
        An unknown scheme, no port, a port that is not an integer in 1..65535.
    """
    try:
        from distributed.comm.addressing import parse_address, parse_host_port
        from distributed.comm.registry import backends
    except ImportError as exc:
        raise ImportError(NEEDS_DASK) from exc
    hint = "expected [SCHEME://]HOST:PORT, e.g. tcp://127.0.0.1:8786"
    try:
        scheme, location = parse_address(address)
        if scheme not in backends:
            raise ValueError(f"unknown scheme {scheme!r} (known: {', '.join(sorted(backends))})")
        if scheme in _HOST_PORT_SCHEMES:
            _, port = parse_host_port(location)
            if not 0 < int(port) < 65536:
                raise ValueError(f"port {port} outside 1..65535")
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{address!r} is not a Dask scheduler address ({exc}); {hint}") from None


def connect(client: Any) -> tuple[Any, bool]:
    """``(client, owned)``: the given ``distributed.Client``, or a new one (owned, to be
    closed by the caller, not made the default) for a scheduler address, which must answer
    within :data:`CONNECT_TIMEOUT` seconds.

    Raises
    ------
    ImportError
        The dask extra is not installed.
    TypeError
        ``client`` is neither a Client nor an address string.
    ValueError
        A malformed address (see :func:`check_address`).
    OSError
        No scheduler answered at the address in time.
    """
    try:
        from distributed import Client
    except ImportError as exc:
        raise ImportError(NEEDS_DASK) from exc
    if isinstance(client, str):
        # A malformed address is refused before a Client exists: a Client that fails to
        # start blocks in its __del__ for a minute and then prints a traceback.
        check_address(client)
        try:
            return Client(client, set_as_default=False, timeout=CONNECT_TIMEOUT), True
        except OSError as exc:  # TimeoutError, refused connections
            raise OSError(
                f"no Dask scheduler at {client} answered within {CONNECT_TIMEOUT:g} s ({exc})"
            ) from None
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
    ``(chunk_index, result)`` as they complete, each released on the cluster once read.
    Closing the generator (or an exception in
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
                i, result = futures.pop(fut), fut.result()
                # Released once read: the cluster keeps no finished result (a worker lost
                # later has nothing of this sweep to recompute).
                fut.release()
                yield i, result
        finally:
            for fut in futures:
                fut.cancel()
    finally:
        if owned:
            cl.close()
