"""Conditional Monte Carlo of the basin fractions (``monte_carlo(..., estimator="conditional")``):
agreement with plain Monte Carlo of the exact engine's labels, determinism, the two stores,
precision targets, the journal, Ctrl-C and the refusals."""

from __future__ import annotations

import random
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cruise_smc import conditional, driver
from cruise_smc.basin import UNDECIDED, Basin
from cruise_smc.errors import InvalidInputError
from cruise_smc.montecarlo import Choice, Normal, Uniform, monte_carlo, relative
from cruise_smc.trajectory import DEFAULT_MAX_EVENTS
from tests.errtools import raises_named
from tests.sigint import interrupt

#: The example notebook's sweep: starts in [-3, 3] x [-2, 2], b and alpha +-30%.
NOTEBOOK = {
    "x1": Uniform(-3, 3),
    "x2": Uniform(-2, 2),
    "b": relative(2.427, 0.3),
    "alpha": relative(4.854, 0.3),
    "beta": 1.0,
}
COND: dict[str, Any] = {"estimator": "conditional", "progress": False}


def _specs() -> list[dict[str, Any]]:
    """20 parameter specs: uniform and normal uncertainty, with d and a target, uniform and
    normal starts, a fixed velocity."""
    out = []
    rng = random.Random(7)
    for i in range(20):
        kind = "normal" if i % 2 else "uniform"
        spec: dict[str, Any] = {
            "x1": Uniform(-3, 3) if i % 3 else Normal(0.5, 1.5),
            "x2": Uniform(-2, 2) if i % 4 else (0.7 if i % 8 == 0 else Normal(-0.2, 1.0)),
            "b": relative(rng.uniform(1.5, 3.0), 0.2, kind),
            "alpha": relative(rng.uniform(5.0, 7.0), 0.15, kind),
            "beta": 1.0 if i % 5 else Uniform(0.8, 1.2),
        }
        if i % 4 >= 2:
            spec["d"] = Uniform(-0.4, 0.4) if i % 2 else 0.3
        if i >= 10:
            spec["target"] = Normal(0.4, 0.3) if i % 2 else Uniform(-1.0, 1.0)
        out.append(spec)
    return out


@pytest.mark.parametrize("i", range(20))
def test_the_estimate_lies_in_plain_monte_carlos_interval(i: int) -> None:
    spec = _specs()[i]
    plain = monte_carlo(spec, 100_000, seed=i, stop_at_arrival=True, progress=False)
    valid = plain.valid
    assert not np.any(plain.outcomes.basin[valid] == UNDECIDED)  # every label decided
    cond = monte_carlo(spec, 4096, seed=i, method="sobol", **COND)
    est = cond.basin_fractions()
    for b, p in plain.basin_fractions(confidence=0.999).items():
        assert p.low <= est[b].value <= p.high, (b, p, est[b])
        assert est[b].half_width < (p.high - p.low) / 4  # the estimate is far narrower


@pytest.mark.parametrize("method", ["random", "sobol", "lhs"])
def test_bit_identical_for_threads_chunks_and_stores(method: str) -> None:
    n = 6000
    want = monte_carlo(NOTEBOOK, n, seed=3, method=method, threads=1, **COND)
    assert want.stopped_by == "n" and want.n_completed == n == want.n_valid
    for kw in ({"threads": 2, "chunk_size": 1000}, {"chunk_size": 777}):
        got = monte_carlo(NOTEBOOK, n, seed=3, method=method, **kw, **COND)
        assert got.stats == want.stats
        assert got.probs is not None and want.probs is not None
        assert np.array_equal(got.probs, want.probs)
    st = monte_carlo(NOTEBOOK, n, seed=3, method=method, rows=False, chunk_size=1000, **COND)
    assert st.stats == want.stats and st.probs is None
    assert str(st.basin_fractions()) == str(want.basin_fractions())
    # The mean over the rows is the merged mean (to rounding).
    assert want.probs is not None
    if method != "sobol":
        got_mean = want.basin_fractions()[Basin.GAMMA_R].value
        assert got_mean == pytest.approx(want.probs[:, 0].mean(), abs=1e-14)


def test_chunks_merged_in_chunk_order_whatever_order_they_finish() -> None:
    sampler, options, _ = conditional.check(_args(NOTEBOOK, 5000, method="sobol"))
    chunks = driver.plan(5000, 600)
    parts = {c: conditional.stats_chunk(sampler, options, *c) for c in chunks}
    want = None
    for c in chunks:
        want = conditional.merge(want, parts[c]["stats"])
    for seed in range(3):
        order = list(chunks)
        random.Random(seed).shuffle(order)
        store = conditional.MergedStore(chunks, None, None)
        for c in order:
            assert store.put(*c, parts[c])
        assert store.result() == want


def _args(spec: dict[str, Any], n: int, **kw: Any) -> dict[str, Any]:
    args: dict[str, Any] = {
        "spec": spec,
        "n": n,
        "seed": 1,
        "method": "random",
        "t_end": None,
        "settle_tol": None,
        "stop_at_arrival": False,
        "max_events": DEFAULT_MAX_EVENTS,
        "relative_accuracy": 0.01,
        "threads": None,
        "chunk_size": 65536,
        "until": None,
        "within": None,
        "maps": None,
        "sensitivity": False,
        "dataset": None,
        "estimator": "conditional",
    }
    args.update(kw)
    return args


def test_sobol_replicates_are_their_own_scrambled_sequences() -> None:
    from scipy.stats import qmc

    sampler, _, _ = conditional.check(_args(NOTEBOOK, 4096, method="sobol"))
    whole = sampler.uniforms(0, 4096)
    assert np.array_equal(
        np.vstack([sampler.uniforms(s, e) for s, e in driver.plan(4096, 333)]), whole
    )
    for r in (0, 5, 15):
        rng = np.random.default_rng(np.random.SeedSequence(1, spawn_key=(r,)))
        seq = qmc.Sobol(d=2, scramble=True, rng=rng).random(256)
        assert np.array_equal(whole[r::16], seq)
    assert np.array_equal(sampler.group(30, 34), [14, 15, 0, 1])


def test_until_stops_at_a_look_in_both_stores() -> None:
    kw: dict[str, Any] = {"seed": 2, "method": "sobol", "chunk_size": 2048, **COND}
    rows = monte_carlo(NOTEBOOK, 2**18, until={"GAMMA_R": 2e-7}, **kw)
    st = monte_carlo(NOTEBOOK, 2**18, until={"GAMMA_R": 2e-7}, rows=False, **kw)
    assert rows.stopped_by == st.stopped_by == "until"
    assert 0 < rows.n_completed < 2**18 and rows.n_completed % 2048 == 0
    assert rows.stats == st.stats and rows.half_widths == st.half_widths
    assert rows.half_widths["GAMMA_R"] <= 2e-7
    level = rows.until_confidence
    assert level is not None and level > 0.95
    est = rows.basin_fractions(confidence=level)[Basin.GAMMA_R]
    assert est.half_width == rows.half_widths["GAMMA_R"]
    assert rows.completed is not None and rows.completed.sum() == rows.n_completed
    # A target out of reach: every draw runs, the half-width reported is over them all.
    far = monte_carlo(NOTEBOOK, 4096, until={"T": 1e-12}, **kw)
    assert far.stopped_by == "n" and far.half_widths["T"] > 1e-12


def test_journal_continues_bit_identical_and_refuses_another_sweep(tmp_path: Path) -> None:
    kw: dict[str, Any] = {"seed": 4, "rows": False, "chunk_size": 1000, **COND}
    fresh = monte_carlo(NOTEBOOK, 5000, **kw)
    first = monte_carlo(NOTEBOOK, 5000, journal=tmp_path / "j", **kw)
    assert first.stats == fresh.stats
    chunk = sorted((tmp_path / "j").glob("chunk-*.json"))
    assert len(chunk) == 5
    chunk[2].unlink()
    again = monte_carlo(NOTEBOOK, 5000, journal=tmp_path / "j", **kw)
    assert again.stats == fresh.stats
    with raises_named(InvalidInputError, "journal", "seed"):
        monte_carlo(NOTEBOOK, 5000, journal=tmp_path / "j", **{**kw, "seed": 5})


def test_resume_of_an_interrupted_sweep() -> None:
    full = monte_carlo(NOTEBOOK, 3000, seed=6, chunk_size=1000, **COND)
    assert full.probs is not None and full.completed is not None
    cut = conditional.ConditionalSweep(
        full.sampler,
        full.options,
        None,
        full.inputs,
        np.where(np.arange(3000)[:, None] < 1000, full.probs, np.nan),
        full.valid,
        np.arange(3000) < 1000,
        "interrupt",
    )
    again = monte_carlo(NOTEBOOK, 3000, seed=6, chunk_size=1000, resume=cut, **COND)
    assert again.stats == full.stats
    with raises_named(InvalidInputError, "resume"):
        monte_carlo(NOTEBOOK, 3000, seed=7, chunk_size=1000, resume=cut, **COND)


def test_robustness_map_averages_f_per_bin() -> None:
    import matplotlib

    matplotlib.use("Agg")
    r = monte_carlo(NOTEBOOK, 4000, seed=8, **COND)
    m = r.robustness_map("b", bins=4, basin="T")
    assert r.inputs is not None and r.probs is not None
    b = r.inputs["b"]
    edges = np.linspace(b.min(), b.max(), 5)
    inside = (b >= edges[1]) & (b < edges[2])
    assert m.n[1] == inside.sum()
    assert m.fraction[1] == pytest.approx(r.probs[inside, Basin.T].mean(), rel=1e-12)
    assert m.low[1] < m.fraction[1] < m.high[1]
    assert np.all(np.diff(m.fraction) > 0)  # T grows with b at fixed alpha on average
    ax = m.plot()
    assert "P(T | parameters)" in ax.get_ylabel() and "b" in ax.get_xlabel()
    two = r.robustness_map("b", "alpha", bins=3)
    assert two.fraction.shape == (3, 3) and two.n.sum() == 4000
    ax2 = two.plot()
    # The long description wraps instead of running off the figure.
    for text in (
        ax.get_title(),
        ax2.get_title(),
        ax.get_ylabel(),
        ax2.figure.axes[-1].get_ylabel(),
    ):
        assert text and max(len(line) for line in text.splitlines()) <= 48, text
    with raises_named(InvalidInputError, "x"):
        r.robustness_map("x1")
    with raises_named(InvalidInputError, "basin"):
        r.robustness_map("b", basin="settle")
    df = r.to_pandas()
    assert list(df.columns) == ["b", "alpha", "P_GAMMA_R", "P_GAMMA_L", "P_T", "valid"]
    assert len(df) == 4000
    assert "Conditional Monte Carlo" in r._repr_html_()


def test_invalid_rows_are_flagged_and_excluded() -> None:
    spec = {**NOTEBOOK, "alpha": Uniform(1.0, 6.0)}  # alpha <= b*beta for part of the draws
    r = monte_carlo(spec, 4000, seed=9, **COND)
    assert r.valid is not None and r.probs is not None
    assert 0 < r.n_valid < 4000 == r.n_completed
    assert np.isnan(r.probs[~r.valid]).all()
    est = r.basin_fractions()[Basin.GAMMA_R]
    assert est.draws == r.n_valid
    assert est.value == pytest.approx(r.probs[r.valid, 0].mean(), abs=1e-14)


def test_what_it_cannot_give_or_condition_on_is_refused_before_any_work(tmp_path: Path) -> None:
    r = monte_carlo(NOTEBOOK, 100, seed=1, **COND)
    for call in (lambda: r.fraction("settle"), lambda: r.times("settle"), r.quantiles):
        with raises_named(InvalidInputError, "estimator", "conditional"):
            call()
    st = monte_carlo(NOTEBOOK, 100, seed=1, rows=False, **COND)
    with raises_named(InvalidInputError, "rows"):
        st.robustness_map("b")
    with raises_named(InvalidInputError, "rows"):
        st.to_pandas()
    bad: list[tuple[dict[str, Any], str]] = [
        ({"spec": {**NOTEBOOK, "x1": Choice((0.0, 1.0))}}, "estimator"),
        ({"dataset": tmp_path / "d"}, "estimator"),
        ({"sensitivity": True}, "estimator"),
        ({"t_end": 5.0}, "estimator"),
        ({"stop_at_arrival": True}, "estimator"),
        ({"max_events": 10}, "estimator"),
        ({"until": {"settle": 1e-3}}, "until"),
        ({"estimator": "other"}, "estimator"),
        ({"method": "sobol", "n": 31}, "n"),
        ({"rows": False, "within": {"settle": [5.0]}}, "estimator"),
        ({"spec": {**NOTEBOOK, "x2": Uniform(-2, 2), "x1": 0.0}, "threads": 0}, "threads"),
    ]
    for kw, name in bad:
        args = {"n": 100, "seed": 1, **COND, **kw}
        spec = args.pop("spec", NOTEBOOK)
        n = args.pop("n")
        with pytest.raises(ValueError) as info:
            monte_carlo(spec, n, **args)
        assert getattr(info.value, "name", None) == name, (kw, info.value)
        assert not (tmp_path / "d").exists()
    from scipy import stats

    ok = monte_carlo({**NOTEBOOK, "x1": stats.norm(0, 1), "x2": 0.5}, 100, seed=1, **COND)
    assert ok.options.x1 == Normal(0.0, 1.0) and ok.options.x2 == 0.5


CHILD = """
import sys
sys.path.insert(0, {root!r})
from cruise_smc.montecarlo import monte_carlo
from cruise_smc.basin import Basin
from tests.core.test_conditional import NOTEBOOK
started()
r = monte_carlo(NOTEBOOK, 2**22, seed=1, threads=1, chunk_size=2**14, progress=False,
                estimator="conditional", rows={rows})
returned()
e = r.basin_fractions()[Basin.GAMMA_R]
result(stopped_by=r.stopped_by, done=r.n_completed, n=r.sampler.n, draws=e.draws,
       finite=e.value == e.value, completed=None if r.completed is None else int(r.completed.sum()))
"""


@pytest.mark.parametrize("rows", [True, False])
def test_ctrl_c_keeps_what_ran(rows: bool) -> None:
    root = str(Path(__file__).resolve().parents[2])
    out = interrupt(
        CHILD.format(root=root, rows=rows), delay=2.5, sig=signal.SIGINT, cwd=Path(root)
    )
    assert out.returncode == 0, out.stderr
    r = out.result
    assert r["stopped_by"] == "interrupt" and 0 < r["done"] < r["n"], r
    assert r["draws"] == r["done"] and r["finite"]
    assert r["completed"] in (None, r["done"])


KILLED = """
import sys
sys.path.insert(0, {root!r})
from cruise_smc.montecarlo import monte_carlo
from tests.core.test_conditional import NOTEBOOK
started()
monte_carlo(NOTEBOOK, {n}, seed=3, threads=1, chunk_size={chunk}, progress=False,
            estimator="conditional", rows=False, journal={journal!r})
returned()
"""


@pytest.mark.slow
def test_sigkill_then_the_same_call_ends_bit_identical(tmp_path: Path) -> None:
    """A statistics-only conditional sweep killed by SIGKILL keeps its journaled chunks; the
    same call continues from them and ends as the uninterrupted sweep does, bit for bit."""
    root = str(Path(__file__).resolve().parents[2])
    folder, n, chunk = tmp_path / "j", 2**21, 2**13
    code = KILLED.format(root=root, n=n, chunk=chunk, journal=str(folder))
    out = interrupt(code, delay=1.5, sig=signal.SIGKILL, cwd=Path(root))
    assert out.returncode == -signal.SIGKILL
    kept = sorted(folder.glob("chunk-*.json"))
    assert 0 < len(kept) < n // chunk, len(kept)
    kw: dict[str, Any] = {"seed": 3, "chunk_size": chunk, "rows": False, **COND}
    again = monte_carlo(NOTEBOOK, n, journal=folder, **kw)
    fresh = monte_carlo(NOTEBOOK, n, **kw)
    assert again.stats == fresh.stats and again.stopped_by == "n"


@pytest.mark.slow
def test_on_dask_the_same_estimate() -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.Client(processes=False, n_workers=2, threads_per_worker=1) as client:
        kw: dict[str, Any] = {"seed": 3, "method": "sobol", "chunk_size": 4096, **COND}
        here = monte_carlo(NOTEBOOK, 2**18, until={"GAMMA_R": 2e-7}, **kw)
        there = monte_carlo(NOTEBOOK, 2**18, until={"GAMMA_R": 2e-7}, client=client, **kw)
        st = monte_carlo(NOTEBOOK, 8000, rows=False, client=client, **kw)
    assert here.stats == there.stats and here.stopped_by == there.stopped_by == "until"
    assert here.n_completed < 2**18
    assert st.stats == monte_carlo(NOTEBOOK, 8000, rows=False, **kw).stats


def test_a_fixed_start_and_a_resume_of_a_statistics_only_sweep_are_refused() -> None:
    fixed = {**NOTEBOOK, "x1": 0.5, "x2": 0.0}
    with raises_named(InvalidInputError, "estimator", "a fixed start"):
        monte_carlo(fixed, 1000, seed=0, **COND)
    st = monte_carlo(NOTEBOOK, 256, seed=0, rows=False, **COND)
    with raises_named(InvalidInputError, "resume", "continues from its journal="):
        monte_carlo(NOTEBOOK, 256, seed=0, resume=st, **COND)


def test_a_look_needs_enough_draws_to_stop_a_sweep() -> None:
    """With chunks of 4 draws the first looks see 4, 8, ... draws: none of them may stop the
    sweep on an interval of a few draws, whatever its width."""
    r = monte_carlo(NOTEBOOK, 4096, seed=0, chunk_size=4, until={"T": 0.4}, **COND)
    assert r.stopped_by == "until" and r.n_completed >= conditional.MIN_LOOK_DRAWS


def test_exact_sums_keep_a_negative_value_whose_halves_cancel() -> None:
    v = np.array([-((2**25 + 1) * (2**27 - 1)) / 2**52])
    got = conditional.exact_sums(v, np.array([0]), 1)
    assert got[0] != 0 and got[0] < 0
