"""Statistics-only sweeps (``monte_carlo(..., rows=False)``, :mod:`cruise_smc.sweepstats`).

The statistics must equal those computed from the in-memory sweep of the same spec (counts
exactly, means and variances to 1e-12, sketch quantiles within the stated relative error),
be bit-identical whatever order the chunks complete in, the thread count or a Dask cluster,
and a journal must survive SIGKILL: the same call again ends bit-identical.
"""

from __future__ import annotations

import json
import random
import signal
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cruise_smc.digital as dg
from cruise_smc import driver, sweepstats
from cruise_smc._sobol import sobol_seek
from cruise_smc.basin import Basin
from cruise_smc.errors import InvalidInputError, MemoryBudgetError
from cruise_smc.montecarlo import Normal, Sampler, Uniform, monte_carlo
from tests.sigint import interrupt

SPEC = {
    "x1": Uniform(-3, 3),
    "x2": Uniform(-3, 3),
    "b": Uniform(2.0, 3.0),
    "alpha": Uniform(8.0, 10.0),
    "beta": 1.0,
}
KW: dict[str, Any] = {"t_end": 20.0, "settle_tol": 0.05, "chunk_size": 3000, "progress": False}
WITHIN = {"settle": [2.0, 5.0], "cruise": [1.0]}
MAPS = [("b", "alpha", "settle", 2.0, 4), ("x1", None, "cruise", None, 5)]
N = 10_000
DIGITAL_SPEC = {"x1": Uniform(-1, 1), "x2": 0.0, "b": 2.427, "alpha": 4.854, "beta": 1.0}


def stats(n: int = N, **kw: Any) -> sweepstats.SweepStats:
    args = {"within": WITHIN, "maps": MAPS, **KW, **kw}
    out = monte_carlo(SPEC, n, seed=5, rows=False, **args)
    assert isinstance(out, sweepstats.SweepStats)
    return out


@pytest.fixture(scope="module")
def pair() -> tuple[Any, sweepstats.SweepStats]:
    return monte_carlo(SPEC, N, seed=5, **KW), stats()


def test_statistics_equal_those_of_the_in_memory_sweep(pair: Any) -> None:
    rows, st = pair
    assert st.stopped_by == "n" and st.n_completed == N and st.chunks_done == st.chunks_total
    # Plain JSON types: a journal read back compares equal to the statistics in memory.
    assert json.loads(json.dumps(st.stats)) == st.stats
    assert st.n_valid == int(rows.valid.sum())
    counts = np.bincount(rows.outcomes.status)
    assert st.status_counts() == {k: int(c) for k, c in enumerate(counts) if c}
    want = rows.basin_fractions()
    got = st.basin_fractions()
    for b in Basin:
        assert (got[b].k, got[b].n, got[b].low, got[b].high) == (
            want[b].k,
            want[b].n,
            want[b].low,
            want[b].high,
        )
    for metric, ts in WITHIN.items():
        for t in ts:
            assert st.fraction(metric, t) == rows.fraction(metric, t)
        assert st.fraction(metric) == rows.fraction(metric)
    a = sweepstats.DEFAULT_ACCURACY
    q = (0.0, 0.01, 0.25, 0.5, 0.9, 0.999, 1.0)
    for metric in ("cruise", "settle", "arrive", "slide"):
        v = rows.times(metric)
        assert st.count(metric) == v.size
        if not v.size:
            assert np.isnan(st.mean(metric)) and st.worst(metric) == (
                pytest.approx(np.nan, nan_ok=True),
                -1,
            )
            continue
        assert st.mean(metric) == pytest.approx(v.mean(), rel=1e-12)
        assert st.variance(metric) == pytest.approx(v.var(), rel=1e-12)
        assert st.variance(metric, ddof=1) == pytest.approx(v.var(ddof=1), rel=1e-12)
        value, index = st.worst(metric)
        assert value == v.max()
        col = {
            "cruise": "time_to_cruise",
            "settle": "settle_time",
            "arrive": "arrival_time",
            "slide": "cruise_duration",
        }[metric]
        masked = np.where(rows.valid, getattr(rows.outcomes, col), -np.inf)
        assert index == int(np.argmax(np.nan_to_num(masked, nan=-np.inf)))
        exact = np.quantile(v, q, method="lower")
        for p, e in zip(q, exact, strict=True):
            assert abs(st.quantiles(metric, (p,))[p] - e) <= a * abs(e) * (1 + 1e-9)
    for x, y, metric, within, bins in MAPS:
        got_map = st.robustness_map(x, y, metric=metric, within=within, bins=bins)
        ok = rows.success(metric, within)[rows.valid]
        xv = rows.inputs[x][rows.valid]
        lo, hi = (SPEC[x].low, SPEC[x].high)  # type: ignore[attr-defined]
        xe = np.linspace(lo, hi, bins + 1)
        np.testing.assert_array_equal(got_map.x_edges, xe)
        if y is None:
            n, _ = np.histogram(xv, xe)
            k, _ = np.histogram(xv[ok], xe)
        else:
            yv = rows.inputs[y][rows.valid]
            ye = np.linspace(SPEC[y].low, SPEC[y].high, bins + 1)  # type: ignore[attr-defined]
            n = np.histogram2d(yv, xv, (ye, xe))[0]
            k = np.histogram2d(yv[ok], xv[ok], (ye, xe))[0]
        np.testing.assert_array_equal(got_map.n, n)
        np.testing.assert_array_equal(got_map.k, k)
    page = st._repr_html_()
    assert f"{N:,} of {N:,} samples" in page and "every sample ran" in page
    assert str(want[Basin.GAMMA_R]) in page and "settle &lt;= 5" in page
    hw = st.half_widths
    assert hw["GAMMA_R"] == pytest.approx((want[Basin.GAMMA_R].high - want[Basin.GAMMA_R].low) / 2)
    f = rows.fraction("settle", 5.0)
    assert hw["settle<=5"] == pytest.approx((f.high - f.low) / 2)


def test_what_needs_rows_is_refused_clearly(pair: Any) -> None:
    st = pair[1]
    for attr in ("outcomes", "inputs", "completed"):
        with pytest.raises(sweepstats.RowsNotKeptError, match="keeps no rows"):
            getattr(st, attr)
    with pytest.raises(sweepstats.RowsNotKeptError, match="keeps no rows"):
        st.to_pandas()
    with pytest.raises(InvalidInputError, match=r"settle <= 3.0 was not declared"):
        st.fraction("settle", 3.0)
    with pytest.raises(InvalidInputError, match="was not declared"):
        st.robustness_map("b", "alpha", metric="settle", within=2.0, bins=5)
    with pytest.raises(InvalidInputError, match="must be one of"):
        st.quantiles("speed")


def test_bad_declarations_are_refused_before_any_work() -> None:
    with pytest.raises(InvalidInputError, match="unknown metric 'speed'"):
        stats(within={"speed": [1.0]})
    with pytest.raises(InvalidInputError, match="'beta' is not an uncertain input"):
        stats(maps=[("beta", None, "settle", None, 3)])
    normal = {**SPEC, "b": Normal(2.5, 0.1)}
    with pytest.raises(InvalidInputError, match="unbounded"):
        monte_carlo(normal, 10, seed=1, rows=False, maps=[("b", None, "settle", None, 3)])
    with pytest.raises(InvalidInputError, match=r"\(x, y, metric, within, bins\)"):
        stats(maps=[("b", "settle")])
    with pytest.raises(InvalidInputError, match="journal: needs rows=False"):
        monte_carlo(SPEC, 10, seed=1, journal="x")
    with pytest.raises(InvalidInputError, match="relative_accuracy"):
        stats(relative_accuracy=1.5)


def test_a_chunk_not_merged_yet_can_be_left_out(tmp_path: Path) -> None:
    chunks = driver.plan(30, 10)
    sampler = Sampler(SPEC, seed=1, n=30)
    spec = sweepstats.stats_spec("exact", sampler, None, None, 0.01)
    from cruise_smc.montecarlo import SweepOptions, run_chunk

    options = SweepOptions(t_end=5.0)
    head = sweepstats.header(sampler, options, spec, 10)
    store = sweepstats.StatsStore(chunks, tmp_path / "j", head)
    parts = {c: sweepstats.stats_task(run_chunk, spec, sampler, options, *c) for c in chunks}
    store.put(0, 10, parts[(0, 10)])
    store.put(20, 30, parts[(20, 30)])  # waits for 10..20
    store.discard(20, 30)
    # Out of the statistics, but its journal record stays (a stop never deletes work).
    assert store.done(20, 30) == 0 and (tmp_path / "j" / "chunk-000000000020.json").exists()
    with pytest.raises(RuntimeError, match="merged"):
        store.discard(0, 10)


def test_completion_order_and_threads_do_not_change_a_bit(pair: Any) -> None:
    want = pair[1].stats
    assert stats(threads=1).stats == want
    assert stats(chunk_size=3000, threads=2).stats == want
    # The store receives the chunks in a shuffled order: merged in chunk order all the same.
    spec = sweepstats.stats_spec("exact", Sampler(SPEC, seed=5, n=N), WITHIN, MAPS, 0.01)
    sampler = Sampler(SPEC, seed=5, n=N)
    from cruise_smc.montecarlo import SweepOptions, run_chunk

    options = SweepOptions(t_end=20.0, settle_tol=0.05)
    chunks = driver.plan(N, 3000)
    parts = {c: sweepstats.stats_task(run_chunk, spec, sampler, options, *c) for c in chunks}
    for seed in range(3):
        order = list(chunks)
        random.Random(seed).shuffle(order)
        store = sweepstats.StatsStore(chunks, None, None)
        for c in order:
            assert store.put(*c, parts[c])
        assert store.result() == want


def test_sobol_seek_equals_fast_forward() -> None:
    from scipy.stats import qmc

    warnings.simplefilter("ignore", UserWarning)
    for d in (1, 4):
        for start in (1, 2, 3, 1023, 1024, 1025, 2**16, 2**16 + 1, 3 * 2**16 + 17, 2**20):
            a = qmc.Sobol(d=d, scramble=True, rng=np.random.default_rng(11)).fast_forward(start)
            b = qmc.Sobol(d=d, scramble=True, rng=np.random.default_rng(11))
            sobol_seek(b, start)
            np.testing.assert_array_equal(a.random(64), b.random(64))
    st = stats(method="sobol", n=4096, chunk_size=1000)
    rows = monte_carlo(SPEC, 4096, seed=5, method="sobol", **{**KW, "chunk_size": 4096})
    assert st.fraction("settle", 2.0) == rows.fraction("settle", 2.0)


def test_lhs_beyond_the_budget_is_refused_by_name() -> None:
    with pytest.raises(MemoryBudgetError, match=r"method='lhs'"):
        monte_carlo(SPEC, 10**9, seed=1, method="lhs", rows=False, memory_budget="1G")
    # random and sobol need one chunk only, whatever n.
    sweepstats.check_memory(Sampler(SPEC, seed=1, n=10**9, method="sobol"), 65536, 200, "1G")


def test_journal_resumes_bit_identical_and_refuses_another_seed(tmp_path: Path, pair: Any) -> None:
    folder = tmp_path / "j"
    first = stats(journal=folder)
    assert first.stats == pair[1].stats
    files = sorted(p.name for p in folder.iterdir())
    assert files[0] == "chunk-000000000000.json" and "header.json" in files
    # Drop two chunk records (as if killed before they were written): the rerun runs only them.
    for name in ("chunk-000000003000.json", "chunk-000000009000.json"):
        (folder / name).unlink()
    again = stats(journal=folder)
    assert again.stats == pair[1].stats and again.stopped_by == "n"
    with pytest.raises(InvalidInputError, match="its seed is 5, this sweep's is 6"):
        monte_carlo(SPEC, N, seed=6, rows=False, within=WITHIN, maps=MAPS, journal=folder, **KW)
    with pytest.raises(InvalidInputError, match="its chunk_size is 3000"):
        stats(journal=folder, chunk_size=2000)
    head = json.loads((folder / "header.json").read_text())
    assert head["n"] == N and head["method"] == "random" and head["engine"] == "exact"


# Chunks of 512 samples that run to max_events: ~0.05 s each on one thread.
SLOW_SPEC = {
    "x1": Uniform(-2, 2),
    "x2": Uniform(-2, 2),
    "b": Uniform(2.3, 2.5),
    "alpha": Uniform(3.9, 5.8),
    "beta": 1.0,
}
SLOW: dict[str, Any] = {"t_end": 200.0, "settle_tol": None, "max_events": 2000, "chunk_size": 512}
CHILD = """
import sys
sys.path.insert(0, {root!r})
from tests.core.test_sweepstats import SLOW_SPEC, SLOW, WITHIN
from cruise_smc.montecarlo import monte_carlo
started()
monte_carlo(SLOW_SPEC, {n}, seed=5, rows=False, within=WITHIN, threads=1, progress=False,
            journal={journal!r}, **SLOW)
returned()
"""


@pytest.mark.slow
def test_sigkill_then_the_same_call_ends_bit_identical(tmp_path: Path) -> None:
    root = str(Path(__file__).resolve().parents[2])
    folder = tmp_path / "j"
    n = 80 * 512
    code = CHILD.format(root=root, n=n, journal=str(folder))
    out = interrupt(code, delay=1.0, sig=signal.SIGKILL, cwd=Path(root))
    assert out.returncode == -signal.SIGKILL
    kept = [p for p in folder.iterdir() if p.name.startswith("chunk-")]
    assert 0 < len(kept) < 80, len(kept)
    kw: dict[str, Any] = {"seed": 5, "rows": False, "within": WITHIN, "progress": False, **SLOW}
    again = monte_carlo(SLOW_SPEC, n, journal=folder, **kw)
    fresh = monte_carlo(SLOW_SPEC, n, **kw)
    assert again.stats == fresh.stats and again.stopped_by == "n"


def test_digital_statistics_equal_those_of_the_in_memory_sweep() -> None:
    kw: dict[str, Any] = {"seed": 2, "t_end": 2.0, "chunk_size": 150}
    rows = dg.monte_carlo(DIGITAL_SPEC, 400, **kw)
    st = dg.monte_carlo(
        DIGITAL_SPEC,
        400,
        rows=False,
        within={"cruise_max": [0.05]},
        maps=[("x1", None, "time_to_cruise", None, 4)],
        **kw,
    )
    assert isinstance(st, sweepstats.SweepStats)
    assert st.status_counts() == {k: int(c) for k, c in enumerate(np.bincount(rows.status)) if c}
    for m in dg.METRIC_NAMES:
        v = rows.metrics[m][rows.valid]
        v = v[np.isfinite(v)]
        assert st.count(m) == v.size
        if v.size:
            assert st.mean(m) == pytest.approx(v.mean(), rel=1e-12, abs=1e-300)
            # Relative to the spread or, for a constant metric (roundoff only), to its scale.
            scale = 1e-12 * float(np.mean(v * v)) + 1e-300
            assert st.variance(m) == pytest.approx(v.var(), rel=1e-12, abs=scale)
            assert st.worst(m)[0] == v.max()
            e = np.quantile(v, 0.5, method="lower")
            assert abs(st.quantiles(m, (0.5,))[0.5] - e) <= 0.01 * abs(e) * (1 + 1e-9)
    v = rows.metrics["cruise_max"][rows.valid]
    assert st.fraction("cruise_max", 0.05).k == int(np.count_nonzero(v <= 0.05))
    with pytest.raises(InvalidInputError, match="no basins"):
        st.basin_fractions()


@pytest.mark.slow
def test_dask_cluster_of_two_processes_is_bit_identical() -> None:
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as cl,
    ):
        cl.wait_for_workers(2, timeout=60)
        for method in ("random", "sobol"):
            local = stats(method=method)
            remote = stats(method=method, client=cl)
            assert remote.stats == local.stats and remote.stopped_by == "n", method
        kw: dict[str, Any] = {"seed": 2, "t_end": 2.0, "chunk_size": 100, "rows": False}
        want = dg.monte_carlo(DIGITAL_SPEC, 300, **kw)
        got = dg.monte_carlo(DIGITAL_SPEC, 300, client=cl, **kw)
        assert got.stats == want.stats
