"""Seeded mutations of a pickled run, and the rule every load of one must follow.

:func:`mutations` yields ``(kind, blob)`` pairs, the kinds in turn: ``flip`` (one byte XORed
with a random nonzero byte), ``truncate`` (the stream cut short), ``float`` (one float64 of
an array or one ``BINFLOAT`` argument set to an edge value or nudged by an ulp), ``code`` (one
byte of a code array: kinds, modes, relay signs), ``length`` (a byte of a length, integer or
memo argument of an opcode) and ``opcode`` (an opcode byte replaced by another opcode).

:func:`check_loads` loads each blob: the load must either raise a clear error (a
``cruise_smc`` error, or one of :data:`STREAM_ERRORS` that ``pickle`` and ``numpy`` raise for
a broken stream, never a ``SystemError``, a ``RuntimeError`` (a panic of the core) or a
``BaseException`` that is not an ``Exception``) or give back a run whose every array is the
original's bit for bit (or, the stream broken, an object that is not a run at all).
"""

from __future__ import annotations

import gc
import pickle
import pickletools
import random
import resource
import struct
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

import cruise_smc as cs

#: What ``pickle`` and ``numpy`` raise for a broken stream (a bad opcode, a truncated frame, a
#: global that does not exist, an array state of the wrong size, an argument of the wrong
#: type): clear errors of the stream itself.
STREAM_ERRORS: tuple[type[BaseException], ...] = (
    pickle.UnpicklingError,
    EOFError,
    TypeError,
    AttributeError,
    ImportError,
    KeyError,
    IndexError,
    OverflowError,
    UnicodeDecodeError,
    ValueError,
    MemoryError,
    struct.error,
)

#: Float values a ``float`` mutation writes (besides the one-ulp nudges).
EDGE_VALUES = (
    0.0,
    -0.0,
    1e300,
    1e308,
    1.7e308,
    sys.float_info.max,
    -sys.float_info.max,
    float("inf"),
    float("nan"),
    5e-324,
    1e-320,
    -123.0,
)

KINDS = ("flip", "truncate", "float", "code", "length", "opcode")

#: Opcodes whose argument is a length, an integer or a memo index.
_ARG_OPCODES = {
    "SHORT_BINUNICODE": 1,
    "BINUNICODE": 4,
    "BINUNICODE8": 8,
    "SHORT_BINBYTES": 1,
    "BINBYTES": 4,
    "BINBYTES8": 8,
    "BYTEARRAY8": 8,
    "FRAME": 8,
    "LONG1": 1,
    "BININT1": 1,
    "BININT2": 2,
    "BININT": 4,
    "BINGET": 1,
    "BINPUT": 1,
    "LONG_BINGET": 4,
    "LONG_BINPUT": 4,
}
_OPCODE_BYTES = [op.code.encode("latin-1") for op in pickletools.opcodes]


def _regions(blob: bytes, arrays: dict[str, np.ndarray], kinds: str) -> list[tuple[int, int]]:
    """``(start, itemsize)`` of the data of each array of a dtype kind in ``kinds`` found in
    the stream (numpy pickles an array's bytes as they are)."""
    out = []
    for a in arrays.values():
        if a.dtype.kind in kinds and a.nbytes:
            data = np.ascontiguousarray(a).tobytes()
            at = blob.find(data)
            if at >= 0:
                out += [(at + i, a.itemsize) for i in range(0, len(data), a.itemsize)]
    return out


def mutations(
    blob: bytes, arrays: dict[str, np.ndarray], n: int, seed: int
) -> Iterator[tuple[str, bytes]]:
    """``n`` seeded mutations of ``blob`` (the pickle of a run whose arrays are ``arrays``),
    the kinds of :data:`KINDS` in turn."""
    rng = random.Random(seed)
    ops = list(pickletools.genops(blob))
    floats = _regions(blob, arrays, "f") + [
        (pos + 1, -8) for op, _, pos in ops if op.name == "BINFLOAT" and pos is not None
    ]
    codes = _regions(blob, arrays, "ui")
    args = [
        (pos + 1, _ARG_OPCODES[op.name])
        for op, _, pos in ops
        if op.name in _ARG_OPCODES and pos is not None
    ]
    starts = [pos for _, _, pos in ops if pos is not None]
    for i in range(n):
        kind = KINDS[i % len(KINDS)]
        b = bytearray(blob)
        if kind == "flip":
            b[rng.randrange(len(b))] ^= rng.randrange(1, 256)
        elif kind == "truncate":
            del b[rng.randrange(len(b)) :]
        elif kind == "float":
            at, size = rng.choice(floats)
            fmt = ">d" if size < 0 else "<d"
            old = struct.unpack(fmt, b[at : at + 8])[0]
            new = rng.choice(
                [*EDGE_VALUES, np.nextafter(old, np.inf), np.nextafter(old, -np.inf), -old]
            )
            b[at : at + 8] = struct.pack(fmt, new)
        elif kind == "code":
            at, size = rng.choice(codes)
            b[at + rng.randrange(size)] = rng.choice([0, 1, 2, 3, 5, 7, 9, 12, 255, 254])
        elif kind == "length":
            at, size = rng.choice(args)
            j = at + rng.randrange(size)
            b[j] = rng.choice([(b[j] + 1) % 256, (b[j] - 1) % 256, 0, 255, rng.randrange(256)])
        else:
            b[rng.choice(starts)] = rng.choice(_OPCODE_BYTES)[0]
        yield kind, bytes(b)


def bits(value: Any) -> Any:
    """A value as comparable bits: arrays by dtype, shape and bytes, floats by their bytes."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, float):
        return struct.pack("<d", value)
    if isinstance(value, tuple | list):
        return tuple(bits(v) for v in value)
    return value


#: Where the package's code lives: a plain ``ValueError`` raised through it is a bug (the
#: package raises ``cruise_smc`` errors for bad input).
PACKAGE = str(Path(cs.__file__).resolve().parent)


def _through_package(exc: BaseException) -> bool:
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_filename.startswith(PACKAGE):
            return True
        tb = tb.tb_next
    return False


#: Address space the loads may add to the process (:func:`bounded_memory`).
HEADROOM = 1 << 30


@contextmanager
def bounded_memory() -> Iterator[None]:
    """Bounds the process's address space to its current size plus :data:`HEADROOM` (Linux;
    elsewhere a no-op): CPython's ``_pickle`` allocates the length of a ``BYTEARRAY8`` opcode
    before reading its bytes, so a damaged stream (an opcode byte turned into ``0x96``, or a
    length that makes a data byte read as one) could ask for gigabytes before its error;
    bounded, that allocation is a ``MemoryError`` at once."""
    statm = Path("/proc/self/statm")
    if not statm.exists():
        yield
        return
    size = int(statm.read_text().split()[0]) * resource.getpagesize()
    old = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (size + HEADROOM, old[1]))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, old)


def check_loads(
    original: Any,
    arrays: Callable[[Any], dict[str, Any]],
    n: int,
    seed: int,
) -> Counter[str]:
    """Loads ``n`` seeded mutations of the pickle of ``original``; returns the outcomes
    counted: ``refused:<error class>``, ``same`` (a run of the original's type whose every
    value of :func:`arrays` is the original's bit for bit) and ``other:<type>`` (the damaged
    stream built an object that is not a run of this type, e.g. the ``bytes`` of an array
    when an opcode became ``STOP``: no run was loaded). Fails on a load that raises anything
    but a clear error (a plain ``ValueError`` through the package's code included), on an
    unraisable exception, and on a run that is not the original.

    CPython's ``_pickle`` may print ``SystemError: deallocated bytearray object has exported
    buffers`` to the standard error when an opcode of a damaged stream became
    ``BYTEARRAY8`` with a length beyond the memory (its ``MemoryError`` is the load's error):
    the stream's own, before any object of the package is involved."""
    blob = pickle.dumps(original)
    want = {k: bits(v) for k, v in arrays(original).items()}
    raw = {k: v for k, v in arrays(original).items() if isinstance(v, np.ndarray)}
    seen: Counter[str] = Counter()
    unraisable: list[str] = []
    hook = sys.unraisablehook
    sys.unraisablehook = lambda u: unraisable.append(f"{type(u.exc_value).__name__}: {u.exc_value}")
    try:
        with bounded_memory():
            for i, (kind, mutated) in enumerate(mutations(blob, raw, n, seed)):
                seen[_load(i, kind, mutated, original, arrays, want)] += 1
            gc.collect()
    finally:
        sys.unraisablehook = hook
    assert not unraisable, f"unraisable exceptions: {unraisable}"
    return seen


def _load(
    i: int,
    kind: str,
    mutated: bytes,
    original: Any,
    arrays: Callable[[Any], dict[str, Any]],
    want: dict[str, Any],
) -> str:
    """One load of :func:`check_loads`: its outcome."""
    where = f"mutation {i} ({kind})"
    try:
        back = pickle.loads(mutated)
    except (SystemError, RuntimeError) as exc:
        raise AssertionError(f"{where}: {type(exc).__name__}: {exc}") from exc
    except cs.CruiseSmcError as exc:
        return f"refused:{type(exc).__name__}"
    except STREAM_ERRORS as exc:
        if type(exc) is ValueError and _through_package(exc):
            raise AssertionError(f"{where}: a plain ValueError from the package: {exc}") from exc
        return f"refused:{type(exc).__name__}"
    except BaseException as exc:
        raise AssertionError(f"{where}: {type(exc).__name__}: {exc}") from exc
    if not isinstance(back, type(original)):
        return f"other:{type(back).__name__}"
    got = {k: bits(v) for k, v in arrays(back).items()}
    diff = [k for k in want if got[k] != want[k]]
    assert not diff, f"{where} loaded a different run: {diff} differ"
    return "same"
