"""``cruise-smc sweep``: a Monte Carlo sweep described by a TOML or YAML config
(:mod:`cruise_smc.sweepconfig`), on the exact engine (:func:`cruise_smc.montecarlo.monte_carlo`)
or the digital one (:func:`cruise_smc.digital.monte_carlo`), its outcomes written to a file;
an interrupted sweep writes ``NAME.partial.SUFFIX``, which ``--resume`` finishes. With
``--dataset DIR`` the rows go to a dataset folder instead (:mod:`cruise_smc.dataset`), durable
chunk by chunk, and the same command again continues an interrupted sweep;
with ``--stats-only`` it keeps no rows, only statistics (:mod:`cruise_smc.sweepstats`),
journaled to a folder; the same command again continues from it."""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .base import PROG, Parser, UsageError, atomic_write, check_memory, check_output_file

if TYPE_CHECKING:
    from ..dataset import DatasetSweep, DigitalDatasetSweep
    from ..montecarlo import SweepResult
    from ..sweepconfig import SweepConfig


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    """Add the ``sweep`` subcommand to ``sub``."""
    p = sub.add_parser(
        "sweep",
        help="Monte Carlo sweep from a TOML or YAML config",
        description="Run a Monte Carlo sweep described by CONFIG (TOML, or YAML with PyYAML) "
        "and write one row per sample to a .parquet, .csv or .nc file (by its suffix).",
        epilog="CONFIG example:\n"
        '  n = 100000\n  seed = 1\n  method = "random"   # or sobol, lhs\n'
        '  output = "sweep.parquet"\n\n  [inputs]\n  x1 = {uniform = [-2, 2]}\n  x2 = 0.0\n'
        "  b = {relative = 0.3, nominal = 2.427}\n  alpha = {normal = [4.854, 0.2]}\n"
        "  beta = 1.0\n\n  [run]\n  t_end = 10.0\n  settle_tol = 0.01\n\n"
        'A digital sweep (cruise_smc.digital.monte_carlo) adds engine = "digital", the '
        "inputs period, counts_per_rev, coulomb, backlash, noise_std, delay, observer, and "
        "[run] t_end, gain, u_max, window, band (see cruise_smc.sweepconfig).\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("config", type=Path, help="sweep description (.toml, .yaml or .yml)")
    p.add_argument(
        "--out",
        type=Path,
        help="output file (.parquet, .csv or .nc); overrides the config's output",
    )
    p.add_argument(
        "--dataset",
        metavar="DIR",
        help="instead of --out: write one Parquet file per chunk to the folder DIR (or the "
        "fsspec URL DIR, e.g. s3://bucket/sweep) as the chunks finish, with its manifest "
        "(durable: a killed sweep loses only the chunks in flight); the same command again "
        "continues it",
    )
    p.add_argument(
        "--storage-options",
        metavar="JSON",
        help="with a --dataset URL: the options of its fsspec filesystem as a JSON object, "
        'e.g. \'{"client_kwargs": {"endpoint_url": "http://localhost:9000"}}\' (merged over '
        "the config's [storage_options] table)",
    )
    p.add_argument("--n", type=int, help="number of samples (overrides the config's n)")
    p.add_argument(
        "--dask", metavar="ADDRESS", help="run the chunks on the Dask scheduler at ADDRESS"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--until",
        metavar="FRACTION:HALF_WIDTH[,...]",
        help="precision targets (exact engine): run chunks until the 95%% interval of each "
        "fraction (GAMMA_R, GAMMA_L, T, or settle, arrive, cruise, optionally with a time "
        "limit such as settle<=5.0) is at most HALF_WIDTH wide on each side, or --n samples "
        "ran; e.g. --until GAMMA_R:1e-4",
    )
    p.add_argument(
        "--resume",
        metavar="FILE",
        help="finish the interrupted sweep saved in FILE (NAME.partial.SUFFIX, written on "
        "Ctrl-C): only the chunks not completed run; same config and --n (or continue the "
        "dataset folder FILE, as --dataset FILE does)",
    )
    add_stats_arguments(p)
    p.set_defaults(func=run)


def run(ns: argparse.Namespace) -> int:
    """Load the config, check the output, the flags and the memory, run the sweep (resumed
    from ``--resume``), print its fractions and quantiles and write its outcomes; a sweep
    interrupted by Ctrl-C or SIGTERM writes its partial file, says how to resume it (or what
    was lost if the file cannot be written) and returns 130."""
    from ..driver import sigterm_as_interrupt

    with sigterm_as_interrupt():
        return _sweep(ns)


def _sweep(ns: argparse.Namespace) -> int:
    """:func:`run`, with SIGTERM already handled as Ctrl-C."""
    from ..montecarlo import SweepResult, monte_carlo
    from ..sweepconfig import check_output, load_config, partial_path, read_partial

    cfg = load_config(ns.config)
    until = parse_until(ns, cfg)
    if ns.storage_options is not None and not is_url(ns.dataset or ns.resume or ""):
        raise UsageError("--storage-options are the options of a --dataset URL: give one")
    if cfg.estimator == "conditional":
        return conditional_sweep(ns, cfg, until)
    if ns.stats_only:
        if ns.dataset is not None:
            raise UsageError("--stats-only keeps no rows: it does not go with --dataset")
        return run_stats(ns, cfg, until)
    for option in ("journal", "within", "map"):
        if getattr(ns, option):
            raise UsageError(f"--{option} needs --stats-only")
    folder = dataset_folder(ns)
    if folder is not None:
        return dataset_sweep(cfg, folder, ns, until)
    out = ns.out if ns.out is not None else cfg.output
    if out is None:
        raise UsageError("sweep needs an output file: --out FILE or output = '...' in the config")
    # Before any work: the output's format, libraries and folder, the flags, the memory.
    check_output(Path(out))
    check_output_file("--out" if ns.out is not None else "config output", Path(out))
    n = cfg.n if ns.n is None else ns.n
    check_memory(
        "--n" if ns.n is not None else "config n",
        f"a sweep of {n} samples ({cfg.engine} engine)",
        n,
        sweep_bytes_per_sample(cfg),
        "sample",
    )
    resume = None
    if ns.resume is not None:
        check_resume_file(Path(ns.resume), partial_path(Path(out)))
        resume = read_partial(Path(ns.resume), cfg, n)
        print(f"{PROG} sweep: resuming {ns.resume}: {resume.n_completed}/{n} samples done")
    if cfg.engine == "digital":
        return _digital_sweep(cfg, n, Path(out), ns, resume)
    assert resume is None or isinstance(resume, SweepResult)  # read_partial of an exact config
    sweep = monte_carlo(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        progress=not ns.no_progress,
        client=ns.dask,
        resume=resume,
        until=until,
        **cfg.options,
    )
    if sweep.n_completed > 0:
        require_valid(
            int(np.count_nonzero(sweep.valid)),
            sweep.n_completed,
            "exact runs",
            "e.g. b <= 0, beta <= 0, alpha <= b*beta + |d|, b, alpha or beta subnormal",
        )
    interrupted = sweep.outcomes.interrupted
    # An interrupted sweep never writes the requested file: NAME.partial.SUFFIX instead.
    path = partial_path(Path(out)) if interrupted else Path(out)
    lost = _write_outcomes(sweep, path, interrupted)
    print(f"cruise-smc sweep: {sweep.n_completed}/{n} samples (seed {cfg.seed}, {cfg.method})")
    say_stopped(ns, sweep)
    fractions = sweep.basin_fractions()
    for line in _sweep_denominators(sweep, next(iter(fractions.values())).n):
        print(f"  {line}")
    for basin, p in fractions.items():
        print(f"  {basin.name:8s} {p}")
    if cfg.options.get("settle_tol") is not None:
        print(f"  settled  {sweep.fraction('settle')}")
        q = sweep.quantiles("settle")
        print("  settle time quantiles (s): " + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items()))
    if interrupted:
        _say_interrupted(ns, sweep.n_completed, n, path, out, lost)
        return 130
    print(f"outcomes written to {path}")
    return 0


def parse_until(ns: argparse.Namespace, cfg: SweepConfig) -> dict[str, float] | None:
    """The precision targets of ``--until`` (``None``: none), checked before any work.

    Raises
    ------
    UsageError
        ``--until`` with a digital sweep (it has no basin or success fractions).
    InvalidInputError
        (named ``--until``) a malformed target.
    """
    if ns.until is None:
        return None
    from ..errors import InvalidInputError
    from ..precision import parse_option, parse_targets

    if cfg.engine == "digital":
        raise UsageError(
            "--until: precision targets are for the exact engine's fractions; "
            "a digital sweep has no basin or success fractions"
        )
    until = parse_option(ns.until)
    try:
        parse_targets(until)  # a malformed target fails before any work
    except InvalidInputError as exc:
        raise InvalidInputError("--until", exc.rule) from None
    return until


def say_stopped(ns: argparse.Namespace, sweep: Any) -> None:
    """With ``--until``, print what stopped the sweep and the targets' half-widths."""
    if ns.until is None:
        return
    widths = ", ".join(f"{k} {v:.3g}" for k, v in sweep.half_widths.items())
    why = {
        "until": "the precision targets were met",
        "n": f"--n samples ran before the targets were met ({ns.until})",
        "interrupt": "interrupted",
    }[sweep.stopped_by]
    print(
        f"  stopped: {why}; half-widths {widths} (intervals at the "
        f"{sweep.until_confidence:.4%} level of each look, 95% over all looks)"
    )


def _digital_sweep(cfg: SweepConfig, n: int, out: Path, ns: argparse.Namespace, resume: Any) -> int:
    """The digital engine's part of :func:`run`."""
    from .. import digital as dg
    from ..sweepconfig import partial_path

    sweep = dg.monte_carlo(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        client=ns.dask,
        resume=resume,
        progress=not ns.no_progress,
        **cfg.options,
    )
    valid = int(np.count_nonzero(sweep.valid))
    if sweep.n_completed > 0:
        require_valid(
            valid,
            sweep.n_completed,
            "digital runs",
            "e.g. period <= 0 or longer than run.t_end, alpha <= b*beta + |d|, counts_per_rev < 0",
        )
    interrupted = sweep.interrupted
    # As the exact sweep: an interrupted sweep writes NAME.partial.SUFFIX, never the file.
    path = partial_path(out) if interrupted else out
    lost = _write_outcomes(sweep, path, interrupted)
    # valid / completed: an interrupted sweep counts the runs that ran, no others.
    print(
        f"cruise-smc sweep (digital): {valid}/{sweep.n_completed} valid runs "
        f"(seed {cfg.seed}, {cfg.method})"
    )
    for metric in ("position_bound", "velocity_bound", "switching_frequency"):
        q = sweep.quantiles(metric)
        print(f"  {metric:20s} 5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}")
    if interrupted:
        _say_interrupted(ns, sweep.n_completed, n, path, out, lost)
        return 130
    print(f"outcomes written to {path}")
    return 0


def check_resume_file(path: Path, expected: Path) -> None:
    """Fail before any work when ``--resume path`` is not a readable file (``expected``: the
    partial file this sweep's output would have, named in the message).

    Raises
    ------
    ValueError
        What is wrong, naming ``--resume`` and the path.
    """
    from ..dataset import MANIFEST

    where = (
        f"an interrupted sweep saves its samples next to its output as NAME.partial.SUFFIX "
        f"(this sweep's: {expected})"
    )
    if path.is_dir():
        raise ValueError(
            f"--resume {path}: is a folder without {MANIFEST}, neither a partial sweep file "
            f"nor a dataset folder; {where}"
        )
    if not path.exists():
        missing = "no such file" if path.parent.is_dir() else f"no folder {path.parent}"
        raise ValueError(f"--resume {path}: {missing}; {where}")
    if not os.access(path, os.R_OK):
        raise ValueError(f"--resume {path}: the file is not readable")


def require_valid(valid: int, n: int, runs: str, domain: str) -> None:
    """Refuse a sweep in which no run is valid (every row status 4): its fractions and
    quantiles would all be NaN.

    Raises
    ------
    ValueError
        ``valid == 0``, with the domain rules an input may break.
    """
    if valid == 0:
        raise ValueError(
            f"none of the {n} {runs} is valid (status 4): an input is outside its domain ({domain})"
        )


def _sweep_denominators(
    sweep: SweepResult | DatasetSweep, decided: int, valid: int | None = None
) -> list[str]:
    """What the fractions of an exact sweep count: the invalid samples left out (how many,
    and the rules they break) and the valid ones whose basin is undecided (``valid``: the
    number of valid samples, counted from ``sweep.valid`` if not given)."""
    done = sweep.n_completed
    valid = int(np.count_nonzero(sweep.valid)) if valid is None else valid
    lines = []
    if valid < done:
        why = ", ".join(f"{rule} ({k})" for rule, k in sweep.invalid_reasons().items())
        lines.append(
            f"INVALID  {done - valid} of {done} samples (status 4, NaN outcomes) break a "
            f"rule: {why}; the fractions count the {valid} valid samples only"
        )
    if decided < valid:
        lines.append(
            f"UNDECIDED {valid - decided} of the {valid} valid samples stopped (settled, at "
            f"t_end or max_events) before their first landing: the basin fractions count the "
            f"other {decided}"
        )
    return lines


def resume_command(ns: argparse.Namespace, path: Path, n: int) -> str:
    """The command that finishes the interrupted sweep saved in ``path``: the one that ran,
    with ``--resume PATH`` (and every option it had that changes the sweep or its output),
    quoted for a POSIX shell so that it works when copied as it is."""
    words = [PROG, "sweep", str(ns.config)]
    if ns.out is not None:
        words += ["--out", str(ns.out)]
    if ns.n is not None:
        words += ["--n", str(n)]
    if ns.dask is not None:
        words += ["--dask", ns.dask]
    if ns.no_progress:
        words.append("--no-progress")
    if ns.until is not None:
        words += ["--until", ns.until]
    words += ["--resume", str(path)]
    return shlex.join(words)


def _say_interrupted(
    ns: argparse.Namespace, done: int, n: int, path: Path, out: Any, lost: str | None
) -> None:
    """What an interrupted sweep saved, where, and how to resume it; or, when its partial
    file could not be written (``lost``: why), that the samples that ran are lost (on
    stderr)."""
    if lost is not None:
        print(
            f"{PROG} sweep: interrupted; the {done} of {n} samples that ran could not be "
            f"saved to {path} ({lost}) and are lost; {out} not written",
            file=sys.stderr,
        )
        return
    print(
        f"{PROG} sweep: interrupted; {done} of {n} samples saved to {path} "
        f"(partial; {out} not written). Resume with: {resume_command(ns, path, n)}",
        file=sys.stderr,
    )


def _write_outcomes(sweep: Any, path: Path, partial: bool) -> str | None:
    """Write the outcomes of ``sweep`` to ``path`` through a temporary file
    (:func:`~cruise_smc.cli.base.atomic_write`: a Ctrl-C or a full disk while writing leaves
    no file at ``path`` that looks complete). A complete sweep that cannot be written raises
    (exit status 1); for an interrupted one (``partial``) the reason it could not be written
    is returned instead (``None``: written), so that the command still exits 130 and says
    what was lost."""
    from ..sweepconfig import write_outcomes

    if not partial:
        atomic_write(path, lambda tmp: write_outcomes(sweep, tmp, partial=False))
        return None
    try:
        atomic_write(path, lambda tmp: write_outcomes(sweep, tmp, partial=True))
    except (OSError, RuntimeError) as exc:  # a full disk, a read-only folder, an HDF error
        return f"{type(exc).__name__}: {exc}"
    return None


def sweep_bytes_per_sample(cfg: SweepConfig) -> int:
    """A lower bound of the bytes per sample a sweep holds at once: its drawn inputs (float64)
    and outcomes, twice (the sweep and the table written), plus the Latin hypercube design
    (float64, one row per sample) with ``method = "lhs"``."""
    from ..batch import empty_outputs

    drawn = 8 * sum(hasattr(v, "ppf") for v in cfg.spec.values())
    if cfg.engine == "digital":
        from ..digital import METRIC_NAMES

        outcomes = 8 * len(METRIC_NAMES) + 1  # float64 metrics, uint8 status
    else:
        outcomes = sum(a.itemsize for a in empty_outputs(1).values()) + 1  # + completed
    return 2 * (drawn + outcomes) + (drawn if cfg.method == "lhs" else 0)


# --- a sweep to a dataset (--dataset DIR) ---------------------------------------------------


def is_url(place: str | Path) -> bool:
    """Whether a ``--dataset`` (or ``--resume``) names a URL other than ``file://``."""
    text = str(place)
    return "://" in text and not text.startswith("file://")


def _place(text: str) -> str | Path:
    """A ``--dataset``/``--resume`` text: a URL stays a ``str``, a ``file://`` URL is its
    local folder, anything else a path."""
    if text.startswith("file://"):
        from .._dataset_store import LocalStore, locate

        store = locate(text)  # refuses a file:// URL with a host, naming dataset
        assert isinstance(store, LocalStore)
        return store.folder
    return text if is_url(text) else Path(text)


def dataset_folder(ns: argparse.Namespace) -> str | Path | None:
    """The dataset of a ``sweep`` command line: ``--dataset DIR``, or ``--resume DIR`` naming
    a dataset folder (one with a manifest) or a URL; ``None`` for a sweep to a file. A URL
    stays a ``str`` (a ``Path`` would fold its ``//``).

    Raises
    ------
    UsageError
        ``--dataset`` with ``--out``, or with a ``--resume`` that names another path.
    """
    from ..dataset import MANIFEST

    if ns.dataset is None:
        place = None if ns.resume is None else _place(ns.resume)
        if isinstance(place, str) or (place is not None and (place / MANIFEST).is_file()):
            return place
        return None
    if ns.out is not None:
        raise UsageError("--dataset DIR replaces --out FILE: give one of them")
    if ns.resume is not None and _same(ns.resume) != _same(ns.dataset):
        raise UsageError(
            f"--resume {ns.resume} is not --dataset {ns.dataset}: a dataset continues from its "
            "own folder (run the same command again, or give --resume the same folder)"
        )
    return _place(ns.dataset)


def _same(text: str) -> str | Path:
    place = _place(text)
    return place.rstrip("/") if isinstance(place, str) else place.absolute()


def storage_options(ns: argparse.Namespace, cfg: SweepConfig) -> dict[str, Any] | None:
    """The fsspec options of a ``--dataset`` URL: the config's ``[storage_options]`` with
    ``--storage-options JSON`` merged over it (``None``: neither given).

    Raises
    ------
    UsageError
        ``--storage-options`` that is not a JSON object.
    """
    import json

    options = dict(cfg.storage_options or {})
    if ns.storage_options is not None:
        try:
            given = json.loads(ns.storage_options)
        except ValueError as exc:
            raise UsageError(f"--storage-options: not JSON ({exc})") from None
        if not isinstance(given, dict):
            raise UsageError("--storage-options: must be a JSON object ({...})")
        options.update(given)
    return options or None


#: Parts of a ``--storage-options`` key whose value a printed command leaves out.
SECRET_KEYS = ("secret", "key", "token", "password", "credential", "sas", "signature")


def _redacted(text: str) -> str:
    """The ``--storage-options`` JSON ``text`` with the values of secret-looking keys (at any
    depth) replaced by ``"<secret>"``; as given when nothing is secret (or it is not JSON)."""
    import json

    hidden = [False]

    def walk(v: Any) -> Any:
        if isinstance(v, dict):
            out = {}
            for k, x in v.items():
                if isinstance(x, str) and any(w in str(k).lower() for w in SECRET_KEYS):
                    hidden[0] = True
                    out[k] = "<secret>"
                else:
                    out[k] = walk(x)
            return out
        return [walk(x) for x in v] if isinstance(v, list) else v

    try:
        shown = walk(json.loads(text))
    except ValueError:
        return text
    return json.dumps(shown) if hidden[0] else text


def continue_command(ns: argparse.Namespace, folder: str | Path, n: int) -> str:
    """The command that continues the sweep into ``folder``: the one that ran (every option
    that changes the sweep), quoted for a POSIX shell so that it works when copied. The
    values of secret-looking ``--storage-options`` keys (:data:`SECRET_KEYS`) are not
    printed: they show as ``"<secret>"``, to be given again."""
    words = [PROG, "sweep", str(ns.config), "--dataset", str(folder)]
    if ns.storage_options is not None:
        words += ["--storage-options", _redacted(ns.storage_options)]
    if ns.n is not None:
        words += ["--n", str(n)]
    if ns.dask is not None:
        words += ["--dask", ns.dask]
    if ns.no_progress:
        words.append("--no-progress")
    if ns.until is not None:
        words += ["--until", ns.until]
    return shlex.join(words)


# --- --stats-only ------------------------------------------------------------------------


def add_stats_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--stats-only`` options of ``sweep`` (a sweep that keeps no rows, only statistics,
    :mod:`cruise_smc.sweepstats`, journaled to a folder next to the config, ``STEM.stats/``, or
    ``--journal DIR``; the same command again continues from the journal)."""
    p.add_argument(
        "--stats-only",
        action="store_true",
        help="keep no rows, only statistics merged chunk by chunk (memory flat in n), "
        "journaled to --journal; no output file",
    )
    p.add_argument(
        "--journal",
        type=Path,
        metavar="DIR",
        help="with --stats-only: the journal folder (default: CONFIG's name with .stats, "
        "next to it); the same command again continues from it",
    )
    p.add_argument(
        "--within",
        action="append",
        default=[],
        metavar="METRIC:T",
        help="with --stats-only: count the samples with METRIC finite and <= T (repeatable), "
        "e.g. settle:5.0",
    )
    p.add_argument(
        "--map",
        action="append",
        default=[],
        metavar="X,Y,METRIC,T,BINS",
        help="with --stats-only: bin a robustness map (repeatable; Y and T may be '-'), "
        "e.g. b,alpha,settle,5.0,12",
    )


def journal_path(ns: argparse.Namespace) -> Path:
    """The journal folder of a stats-only sweep: ``--journal`` or ``CONFIG.stem + ".stats"``
    next to the config."""
    if ns.journal is not None:
        return Path(ns.journal)
    cfg = Path(ns.config)
    return cfg.with_name(cfg.stem + ".stats")


def _number(option: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{option}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UsageError(f"{option}: {text!r} is not a finite number")
    return value


def parse_within(items: list[str]) -> dict[str, list[float]]:
    """``--within METRIC:T`` options as ``{metric: [t, ...]}``."""
    out: dict[str, list[float]] = {}
    for item in items:
        metric, sep, t = item.partition(":")
        if not sep or not metric:
            raise UsageError(f"--within: expected METRIC:T, e.g. settle:5.0, got {item!r}")
        out.setdefault(metric, []).append(_number("--within", t))
    return out


def parse_maps(items: list[str]) -> list[tuple[Any, ...]]:
    """``--map X,Y,METRIC,T,BINS`` options as ``(x, y, metric, t, bins)`` (``-``: None)."""
    out = []
    for item in items:
        parts = item.split(",")
        if len(parts) != 5:
            raise UsageError(
                f"--map: expected X,Y,METRIC,T,BINS, e.g. b,alpha,settle,5.0,12, got {item!r}"
            )
        x, y, metric, t, bins = (p.strip() for p in parts)
        if not bins.isdigit():
            raise UsageError(f"--map: BINS must be a positive integer, got {bins!r}")
        out.append(
            (
                x,
                None if y == "-" else y,
                metric,
                None if t == "-" else _number("--map", t),
                int(bins),
            )
        )
    return out


def stats_command(ns: argparse.Namespace) -> str:
    """The ``--stats-only`` command that ran (and that continues it), quoted for a POSIX shell."""
    words = [PROG, "sweep", str(ns.config), "--stats-only", "--journal", str(journal_path(ns))]
    if ns.n is not None:
        words += ["--n", str(ns.n)]
    for item in ns.within:
        words += ["--within", item]
    for item in ns.map:
        words += ["--map", item]
    if ns.dask is not None:
        words += ["--dask", ns.dask]
    if ns.no_progress:
        words.append("--no-progress")
    if ns.until is not None:
        words += ["--until", ns.until]
    return shlex.join(words)


def dataset_sweep(
    cfg: SweepConfig, folder: str | Path, ns: argparse.Namespace, until: dict[str, float] | None
) -> int:
    """``sweep CONFIG --dataset DIR``: run the sweep ``cfg`` into ``folder`` (a path, or a URL
    with the storage options of :func:`storage_options`; :mod:`cruise_smc.dataset`: one
    Parquet file per chunk and a manifest, durable as each chunk finishes; continued if it
    holds the same sweep), print its
    fractions and quantiles (scanned from the files); an interrupted sweep says how many
    samples are durable and the command that continues it, and returns 130."""
    from .. import digital as dg
    from ..dataset import durable_rows
    from ..montecarlo import monte_carlo

    n = cfg.n if ns.n is None else ns.n
    options = None
    if is_url(folder):
        from ..dataset import check_storage

        options = storage_options(ns, cfg)
        check_storage(folder, options)  # an unknown protocol: refused before anything is read
    # Read before the sweep checks the folder is this sweep's.
    before = durable_rows(folder, options)
    common: dict[str, Any] = {
        "storage_options": options,
        "seed": cfg.seed,
        "method": cfg.method,
        "progress": not ns.no_progress,
        "client": ns.dask,
        **cfg.options,
    }
    sweep: DatasetSweep | DigitalDatasetSweep
    if cfg.engine == "digital":
        sweep = dg.monte_carlo(cfg.spec, n, dataset=folder, **common)
        _digital_dataset_summary(sweep, cfg)
    else:
        sweep = monte_carlo(cfg.spec, n, dataset=folder, until=until, **common)
        _exact_dataset_summary(sweep, cfg)
        say_stopped(ns, sweep)
    done = sweep.n_completed
    files = len(sweep.files)
    chunk_files = f"{files} chunk file" + ("" if files == 1 else "s")
    if before:
        print(f"  continued: {before} of these samples were already durable in {folder}")
    if sweep.interrupted:
        again = continue_command(ns, folder, n)
        hidden = " (give each <secret> storage option again)" if "<secret>" in again else ""
        print(
            f"{PROG} sweep: interrupted; {done} of {n} samples are durable in {folder} "
            f"({chunk_files}; the chunks in flight were lost). Continue with: {again}{hidden}",
            file=sys.stderr,
        )
        return 130
    print(f"dataset written to {folder} ({chunk_files} and its manifest)")
    return 0


def _exact_dataset_summary(sweep: DatasetSweep, cfg: SweepConfig) -> None:
    """Print what :func:`cruise_smc.cli.sweep.run` prints of an exact sweep, scanned from
    the dataset."""
    done, valid = sweep.n_completed, sweep.n_valid
    if done > 0:
        require_valid(valid, done, "exact runs", "e.g. b <= 0, beta <= 0, alpha <= b*beta + |d|")
    print(f"{PROG} sweep: {done}/{sweep.n} samples (seed {cfg.seed}, {cfg.method})")
    fractions = sweep.basin_fractions()
    for line in _sweep_denominators(sweep, next(iter(fractions.values())).n, valid):
        print(f"  {line}")
    for basin, p in fractions.items():
        print(f"  {basin.name:8s} {p}")
    if cfg.options.get("settle_tol") is not None:
        print(f"  settled  {sweep.fraction('settle')}")
        q = sweep.quantiles("settle")
        print("  settle time quantiles (s): " + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items()))


def _digital_dataset_summary(sweep: DigitalDatasetSweep, cfg: SweepConfig) -> None:
    """Print what :func:`cruise_smc.cli.sweep.run` prints of a digital sweep, scanned from
    the dataset."""
    done, valid = sweep.n_completed, sweep.n_valid
    if done > 0:
        require_valid(
            valid,
            done,
            "digital runs",
            "e.g. period <= 0 or longer than run.t_end, alpha <= b*beta + |d|, counts_per_rev < 0",
        )
    print(f"{PROG} sweep (digital): {valid}/{done} valid runs (seed {cfg.seed}, {cfg.method})")
    for metric in ("position_bound", "velocity_bound", "switching_frequency"):
        q = sweep.quantiles(metric)
        print(f"  {metric:20s} 5% {q[0]:.4g}, 50% {q[1]:.4g}, 95% {q[2]:.4g}")


def run_stats(ns: argparse.Namespace, cfg: Any, until: dict[str, float] | None) -> int:
    """Run the stats-only sweep of ``cfg``, print its statistics; 130 if interrupted (what
    ran is in the journal, and the same command continues it)."""
    from .. import digital as dg
    from ..montecarlo import monte_carlo

    if ns.out is not None or ns.resume is not None:
        raise UsageError(
            "--stats-only writes no outcome file and continues from its --journal: "
            "drop --out and --resume"
        )
    n = cfg.n if ns.n is None else ns.n
    journal = journal_path(ns)
    sweep = dg.monte_carlo if cfg.engine == "digital" else monte_carlo
    extra: dict[str, Any] = {} if until is None else {"until": until}
    st = sweep(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        progress=not ns.no_progress,
        client=ns.dask,
        rows=False,
        within=parse_within(ns.within),
        maps=parse_maps(ns.map),
        journal=journal,
        **extra,
        **cfg.options,
    )
    engine = " (digital)" if cfg.engine == "digital" else ""
    print(
        f"{PROG} sweep{engine}: {st.n_completed}/{n} samples, statistics only "
        f"(seed {cfg.seed}, {cfg.method}; journal {journal})"
    )
    say_stopped(ns, st)
    acc = f"{st.spec.accuracy:.0%}"
    if cfg.engine == "digital":
        metrics: tuple[str, ...] = ("position_bound", "velocity_bound", "switching_frequency")
    else:
        for basin, p in st.basin_fractions().items():
            print(f"  {basin.name:8s} {p}")
        metrics = ("settle",) if cfg.options.get("settle_tol") is not None else ()
        if metrics:
            print(f"  settled  {st.fraction('settle')}")
    for metric, ts in st.spec.within:
        for t in ts:
            print(f"  {metric} <= {t:g}: {st.fraction(metric, t)}")
    for metric in metrics:
        q = st.quantiles(metric, (0.05, 0.5, 0.95))
        worst, index = st.worst(metric)
        print(
            f"  {metric} quantiles (to {acc}): "
            + ", ".join(f"{k:.0%} {v:.4g}" for k, v in q.items())
            + f"; worst {worst:.4g} (sample {index})"
        )
    if st.interrupted:
        print(
            f"{PROG} sweep: interrupted; {st.n_completed} of {n} samples kept in the journal "
            f"{journal} (the chunks in flight are lost). Continue with: {stats_command(ns)}",
            file=sys.stderr,
        )
        return 130
    return 0


def conditional_sweep(ns: argparse.Namespace, cfg: SweepConfig, until: Any) -> int:
    """The sweep of a config with ``estimator = "conditional"`` (:mod:`cruise_smc.conditional`):
    print its basin fractions with their 95% intervals; with an output file, write the draws
    and their basin probabilities (``to_pandas()``); with ``--stats-only`` keep no rows (a
    ``--journal`` continues it). 130 if interrupted (nothing is written; a journal keeps what
    ran)."""
    from ..montecarlo import monte_carlo
    from ..sweepconfig import check_output

    for option in ("dataset", "resume", "within", "map"):
        if getattr(ns, option):
            raise UsageError(f"--{option} does not go with estimator = 'conditional'")
    out = None if ns.stats_only else (ns.out if ns.out is not None else cfg.output)
    if out is not None:
        check_output(Path(out))
        check_output_file("--out" if ns.out is not None else "config output", Path(out))
    n = cfg.n if ns.n is None else ns.n
    journal = journal_path(ns) if ns.stats_only else None
    sweep = monte_carlo(
        cfg.spec,
        n,
        seed=cfg.seed,
        method=cfg.method,
        estimator="conditional",
        progress=not ns.no_progress,
        client=ns.dask,
        until=until,
        rows=not ns.stats_only,
        journal=journal,
        **cfg.options,
    )
    print(
        f"{PROG} sweep: {sweep.n_completed}/{n} parameter draws, conditional estimator "
        f"(seed {cfg.seed}, {cfg.method}; {sweep.n_valid} valid, {sweep.seconds:.3g} s)"
    )
    say_stopped(ns, sweep)
    for basin, e in sweep.basin_fractions().items():
        print(f"  {basin.name:8s} {e}")
    if sweep.stopped_by == "interrupt":
        kept = f"kept in the journal {journal}" if journal is not None else "not written"
        print(f"{PROG} sweep: interrupted; the draws are {kept}", file=sys.stderr)
        return 130
    if out is not None:
        from ..sweepconfig import write_outcomes

        atomic_write(Path(out), lambda tmp: write_outcomes(sweep, tmp))
        print(f"draws written to {out}")
    return 0
