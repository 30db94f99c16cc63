"""Sweeps streamed to a dataset (``monte_carlo(..., dataset=)``, :mod:`cruise_smc.dataset`).

The dataset must hold, bit for bit, the rows of the in-memory sweep (the columns of a partial
outcome file), read as one table by pyarrow and dask; the result must answer exactly as the
in-memory result does; a sweep stopped (Ctrl-C, a full disk) keeps its finished chunks and
continues to the same files; a folder of another sweep, or a damaged one, is refused before
any work.
"""

from __future__ import annotations

import errno
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")
pads = pytest.importorskip("pyarrow.dataset")

import cruise_smc as cs  # noqa: E402
import cruise_smc.dataset as cds  # noqa: E402
import cruise_smc.digital as dg  # noqa: E402
import cruise_smc.montecarlo as mc  # noqa: E402
from cruise_smc.errors import InvalidInputError, MemoryBudgetError  # noqa: E402
from cruise_smc.montecarlo import Normal, Uniform, monte_carlo, relative  # noqa: E402
from cruise_smc.sweepconfig import write_outcomes  # noqa: E402

SPEC = {
    "x1": Uniform(-3, 3),
    "x2": Uniform(-1, 1),
    "b": relative(2.4, 0.5),
    "alpha": Uniform(1.0, 6.0),  # some samples break Theorem 5: invalid rows
    "beta": 1.0,
    "d": Normal(0.0, 0.1),
}
N = 9000
KW: dict[str, Any] = {"seed": 3, "t_end": 10.0, "settle_tol": 0.01, "progress": False}
CHUNK = 2048
DIGITAL_SPEC = {
    "x1": Uniform(-1, 1),
    "x2": 0.0,
    "b": 2.427,
    "alpha": 4.854,
    "beta": 1.0,
    "period": Uniform(1e-3, 8e-3),
    "coulomb": Uniform(0.0, 0.3),
}
DIGITAL_KW: dict[str, Any] = {"seed": 5, "t_end": 2.0}


@pytest.fixture(scope="module")
def memory_sweep() -> mc.SweepResult:
    sweep = monte_carlo(SPEC, N, **KW)
    assert isinstance(sweep, mc.SweepResult)
    return sweep


@pytest.fixture(scope="module")
def dataset_sweep(tmp_path_factory: pytest.TempPathFactory) -> cds.DatasetSweep:
    root = tmp_path_factory.mktemp("ds") / "sweep"
    sweep = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert isinstance(sweep, cds.DatasetSweep)
    return sweep


def reference_table(sweep: Any, tmp_path: Path) -> Any:
    """The rows of an in-memory sweep as its partial Parquet outcome file holds them."""
    path = tmp_path / "ref.parquet"
    write_outcomes(sweep, path, partial=True)
    return pq.read_table(path)


def assert_same_table(got: Any, want: Any) -> None:
    assert got.schema.names == want.schema.names
    assert got.schema.types == want.schema.types
    for name in want.schema.names:
        a, b = got.column(name).combine_chunks(), want.column(name).combine_chunks()
        if pa.types.is_floating(a.type):  # bit for bit, NaN and -0.0 included
            a, b = (np.asarray(x.to_numpy(zero_copy_only=False)).view(np.uint64) for x in (a, b))
            assert np.array_equal(a, b), name
        else:
            assert a.equals(b), name


def files_of(sweep: Any) -> dict[str, str]:
    return {e["file"]: e["sha256"] for e in sweep.manifest["chunks"].values()}


# -- the rows -------------------------------------------------------------------------------


def test_the_dataset_holds_the_rows_of_the_in_memory_sweep_bit_for_bit(
    memory_sweep: mc.SweepResult, dataset_sweep: cds.DatasetSweep, tmp_path: Path
) -> None:
    want = reference_table(memory_sweep, tmp_path)
    # The folder itself, as pyarrow reads it (the manifest's leading _ keeps it out).
    assert_same_table(pads.dataset(dataset_sweep.root).to_table(), want)
    assert_same_table(dataset_sweep.to_pandas(), want)
    assert len(dataset_sweep.files) == -(-N // CHUNK)
    assert [f.name for f in dataset_sweep.files] == sorted(p.name for p in dataset_sweep.files)
    assert dataset_sweep.n_completed == N and not dataset_sweep.interrupted


def test_dask_reads_the_dataset_as_one_table(
    memory_sweep: mc.SweepResult, dataset_sweep: cds.DatasetSweep, tmp_path: Path
) -> None:
    dd = pytest.importorskip("dask.dataframe")
    got = dd.read_parquet(str(dataset_sweep.root)).compute().reset_index(drop=True)
    want = reference_table(memory_sweep, tmp_path).to_pandas()
    assert list(got.columns) == list(want.columns)
    for name in want.columns:
        assert got[name].dtype == want[name].dtype, name
        assert got[name].equals(want[name]), name


def test_a_file_url_is_the_folder_it_names(dataset_sweep: cds.DatasetSweep, tmp_path: Path) -> None:
    url = (tmp_path / "d d").as_uri()  # file:///.../d%20d
    ds = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=url, **KW)
    assert ds.root == tmp_path / "d d" and files_of(ds) == files_of(dataset_sweep)
    assert files_of(cds.read_dataset(url)) == files_of(dataset_sweep)


def test_polars_scans_the_dataset_as_one_table(
    memory_sweep: mc.SweepResult, dataset_sweep: cds.DatasetSweep, tmp_path: Path
) -> None:
    pl = pytest.importorskip("polars")
    got = pl.scan_parquet(str(dataset_sweep.root / "*.parquet")).collect()
    want = pl.from_arrow(reference_table(memory_sweep, tmp_path))
    assert isinstance(want, pl.DataFrame)
    assert got.columns == want.columns
    # Categorical labels compare as their strings; every other column value for value.
    cast = {c: pl.String for c, t in want.schema.items() if t == pl.Categorical}
    assert got.cast(cast).equals(want.cast(cast)), "polars reads other rows"
    assert got["sample_index"].to_list() == list(range(N))


def test_the_result_answers_exactly_as_the_in_memory_result(
    memory_sweep: mc.SweepResult, dataset_sweep: cds.DatasetSweep
) -> None:
    mem, ds = memory_sweep, dataset_sweep
    assert ds.n_valid == int(np.count_nonzero(mem.valid)) < N  # some rows are invalid
    for method in ("wilson", "clopper-pearson"):
        assert ds.basin_fractions(0.9, method) == mem.basin_fractions(0.9, method)
    for metric in ("cruise", "settle", "arrive"):
        assert ds.fraction(metric) == mem.fraction(metric)
        assert ds.fraction(metric, within=2.5) == mem.fraction(metric, within=2.5)
    q = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 0.95, 0.999, 1.0)
    for metric in ("cruise", "settle", "arrive", "slide"):
        assert ds.quantiles(metric, q) == mem.quantiles(metric, q), metric
        times = ds.times(metric)
        assert times.column_names == [metric]
        np.testing.assert_array_equal(times.column(metric).to_numpy(), mem.times(metric))
    assert ds.invalid_reasons() == mem.invalid_reasons()
    for args in (("b",), ("alpha", "b"), ("x1", "d")):
        got = ds.robustness_map(*args, metric="settle", within=3.0, bins=7)
        want = mem.robustness_map(*args, metric="settle", within=3.0, bins=7)
        for field in ("x_edges", "y_edges", "n", "k", "fraction", "low", "high"):
            a, b = getattr(got, field), getattr(want, field)
            assert (a is None and b is None) or np.array_equal(a, b, equal_nan=True), field
    with pytest.raises(ValueError, match="not an uncertain input"):
        ds.robustness_map("beta")
    with pytest.raises(ValueError, match="metric must be"):
        ds.fraction("slide")


def test_the_whole_sweep_arrays_are_refused_saying_why(dataset_sweep: cds.DatasetSweep) -> None:
    for name in ("outcomes", "inputs", "completed", "valid"):
        with pytest.raises(AttributeError, match="keeps no arrays of length n"):
            getattr(dataset_sweep, name)


def test_tables_above_the_memory_budget_are_refused_naming_it(
    dataset_sweep: cds.DatasetSweep,
) -> None:
    small = cds.read_dataset(dataset_sweep.root, memory_budget=10_000)
    with pytest.raises(MemoryBudgetError, match="10000 bytes") as err:
        small.to_pandas()
    assert err.value.budget == 10_000
    with pytest.raises(MemoryBudgetError, match="settle times"):
        small.times("settle")
    # The statistics scan in batches: they stay within any budget.
    assert small.quantiles("settle") == dataset_sweep.quantiles("settle")


def test_a_sweep_above_the_in_memory_budget_runs_to_a_dataset(tmp_path: Path) -> None:
    n, budget = 60_000, "3M"  # the in-memory sweep needs ~6 MB, a chunk of 1024 ~0.4 MB
    with pytest.raises(MemoryBudgetError, match="n"):
        monte_carlo(SPEC, n, memory_budget=budget, **KW)
    sweep = monte_carlo(
        SPEC, n, chunk_size=1024, memory_budget=budget, dataset=tmp_path / "d", **KW
    )
    assert sweep.n_completed == n


@pytest.mark.parametrize("size", [1, 2, 7, 1000])
def test_the_out_of_core_selection_is_numpys_quantile(
    size: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cds, "SELECT_ROWS", 3)  # every pass refines: the worst case
    rng = np.random.default_rng(size)
    values = np.concatenate(
        [rng.normal(size=size), np.repeat(rng.normal(size=3), size), [0.0, -0.5, 1e300, -1e-300]]
    )
    q = np.array([0.0, 1e-9, 0.1, 0.25, 0.5, 0.5 + 1e-12, 0.9, 0.999, 1.0])

    def batches() -> Iterator[np.ndarray]:
        yield from np.array_split(values, 5)

    got = cds.exact_quantiles(batches, q)
    assert np.array_equal(got, np.quantile(values, q))
    assert np.isnan(cds.exact_quantiles(lambda: iter([np.zeros(0)]), q)).all()


# -- durable chunks -------------------------------------------------------------------------


def test_a_ctrl_c_keeps_the_finished_chunks_and_the_same_call_continues(
    dataset_sweep: cds.DatasetSweep, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    real = mc.run_chunk

    def stopped(sampler: Any, options: Any, start: int, stop: int) -> dict[str, Any]:
        if start >= 2 * CHUNK:
            raise KeyboardInterrupt
        return real(sampler, options, start, stop)

    monkeypatch.setattr(mc, "run_chunk", stopped)
    root = tmp_path / "d"
    cut = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert cut.interrupted and cut.n_completed == 2 * CHUNK
    assert len(json.loads((root / cds.MANIFEST).read_text())["chunks"]) == 2
    monkeypatch.setattr(mc, "run_chunk", real)
    again = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert not again.interrupted
    assert files_of(again) == files_of(dataset_sweep)  # the same bytes, file by file


def test_a_chunk_cut_short_by_ctrl_c_is_not_written_and_runs_again(
    dataset_sweep: cds.DatasetSweep, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    real = mc.run_chunk

    def cut(sampler: Any, options: Any, start: int, stop: int) -> dict[str, Any]:
        part = dict(real(sampler, options, start, stop))
        if start == CHUNK:  # as after a Ctrl-C inside the batch: the last rows did not run
            part["status"] = np.array(part["status"])
            part["status"][100:] = mc.RunStatus.NOT_RUN
        return part

    monkeypatch.setattr(mc, "run_chunk", cut)
    root = tmp_path / "d"
    stopped = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert stopped.interrupted and stopped.n_completed == CHUNK  # whole chunks only
    assert sorted(p.name for p in root.iterdir()) == [cds.MANIFEST, cds.chunk_file(0)]
    monkeypatch.setattr(mc, "run_chunk", real)
    again = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert files_of(again) == files_of(dataset_sweep)


def test_a_full_disk_keeps_the_finished_chunks_and_says_what_was_lost(
    dataset_sweep: cds.DatasetSweep, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    real = pq.write_table
    calls = []

    def full(table: Any, where: Any, **kw: Any) -> None:
        calls.append(where)
        if len(calls) == 3:
            Path(where).write_bytes(b"half a file")
            raise OSError(errno.ENOSPC, "No space left on device")
        real(table, where, **kw)

    monkeypatch.setattr(pq, "write_table", full)
    root = tmp_path / "d"
    with pytest.raises(OSError, match=f"the {2 * CHUNK} of {N} samples of its 2 finished") as e:
        monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert e.value.errno == errno.ENOSPC and "in flight were lost" in str(e.value)
    assert sorted(p.name for p in root.iterdir()) == [
        cds.MANIFEST,
        cds.LOG,  # the two chunks' records, not yet folded into the manifest
        cds.chunk_file(0),
        cds.chunk_file(CHUNK),
    ]  # no temporary file left behind
    monkeypatch.setattr(pq, "write_table", real)
    again = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert files_of(again) == files_of(dataset_sweep)


def test_a_chunk_file_without_a_manifest_entry_is_written_again(
    dataset_sweep: cds.DatasetSweep, tmp_path: Path
) -> None:
    root = tmp_path / "d"
    monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    manifest = json.loads((root / cds.MANIFEST).read_text())
    del manifest["chunks"][str(CHUNK)]  # killed between the file's rename and its record
    (root / cds.MANIFEST).write_text(json.dumps(manifest))
    (root / cds.chunk_file(CHUNK)).write_bytes(b"garbage")
    (root / f".{cds.chunk_file(0)[:-8]}.123-abcd.writing.parquet").write_bytes(b"partial")
    again = monte_carlo(SPEC, N, chunk_size=CHUNK, dataset=root, **KW)
    assert files_of(again) == files_of(dataset_sweep)
    assert not [p for p in root.iterdir() if p.name.startswith(".")]


def test_the_manifest_log_is_folded_rarely_and_a_torn_last_line_is_ignored(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each chunk's record is appended to the log; the manifest is rewritten only when the log
    is as long as it (a handful of times for 400 chunks, not 400); a record torn by a kill
    is not durable, a damaged line before the last is refused."""
    writes: list[int] = []
    real = cds.ChunkFiles.write

    def counted(self: cds.ChunkFiles) -> None:
        writes.append(len(self.manifest["chunks"]))
        real(self)

    monkeypatch.setattr(cds.ChunkFiles, "write", counted)
    root = tmp_path / "d"
    small = {**KW, "t_end": 1.0, "settle_tol": None}
    whole = monte_carlo(SPEC, 40_000, chunk_size=100, dataset=root, **small)
    assert whole.n_completed == 40_000 and not (root / cds.LOG).exists()
    assert len(writes) <= 6, writes  # created, folded at ~65, ~131, ~263 records, the end
    monkeypatch.undo()
    # Killed while appending the record of chunk 300: the log's last line is torn.
    manifest = json.loads((root / cds.MANIFEST).read_text())
    records = [manifest["chunks"].pop(str(s)) for s in range(29_000, 40_000, 100)]
    (root / cds.MANIFEST).write_text(json.dumps(manifest))
    lines = [json.dumps({"put": r}) for r in records[:10]]
    (root / cds.LOG).write_text("\n".join(lines) + "\n" + lines[-1][:40])
    assert cds.read_manifest(root)["chunks"].keys() == {str(s) for s in range(0, 30_000, 100)}
    again = monte_carlo(SPEC, 40_000, chunk_size=100, dataset=root, **small)
    assert files_of(again) == files_of(whole) and not (root / cds.LOG).exists()
    (root / cds.LOG).write_text("not a record\n" + lines[0] + "\n")
    with pytest.raises(InvalidInputError, match="line 1 is not a record"):
        cds.read_dataset(root)


# -- refusals -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"seed": 4}, "seed 3 there, 4 in this sweep"),
        ({"chunk_size": 1024}, "chunk size 2048 there, 1024 in this sweep"),
        ({"n": N + 1}, f"n {N} there, {N + 1} in this sweep"),
        ({"method": "sobol"}, "method 'random' there, 'sobol' in this sweep"),
        ({"t_end": 9.0}, "another sweep: options "),
        ({"spec": {**SPEC, "x1": Uniform(-3, 2)}}, "another sweep: inputs \\(spec\\) "),
    ],
)
def test_a_dataset_of_another_sweep_is_refused_naming_the_difference(
    dataset_sweep: cds.DatasetSweep, change: dict[str, Any], named: str
) -> None:
    args: dict[str, Any] = {"spec": SPEC, "n": N, "chunk_size": CHUNK, **KW, **change}
    before = (dataset_sweep.root / cds.MANIFEST).read_bytes()
    with pytest.raises(InvalidInputError, match=named) as err:
        monte_carlo(args.pop("spec"), args.pop("n"), dataset=dataset_sweep.root, **args)
    assert err.value.name == "dataset"
    assert (dataset_sweep.root / cds.MANIFEST).read_bytes() == before


def test_a_digital_sweep_is_refused_in_an_exact_dataset(dataset_sweep: cds.DatasetSweep) -> None:
    with pytest.raises(InvalidInputError, match="engine 'exact' there, 'digital' in this sweep"):
        dg.monte_carlo(DIGITAL_SPEC, N, dataset=dataset_sweep.root, **DIGITAL_KW)


def test_damaged_and_unusable_folders_are_refused_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def never(*args: Any) -> Any:
        raise AssertionError("a chunk ran")

    root = tmp_path / "d"
    monte_carlo(SPEC, 3000, chunk_size=1000, dataset=root, **KW)
    monkeypatch.setattr(cds, "write_chunk", never)
    part = root / cds.chunk_file(1000)
    data = part.read_bytes()
    part.write_bytes(data[:-1] + bytes([data[-1] ^ 1]))
    with pytest.raises(InvalidInputError, match="SHA-256 digest"):
        monte_carlo(SPEC, 3000, chunk_size=1000, dataset=root, **KW)
    part.unlink()
    with pytest.raises(InvalidInputError, match="is missing"):
        monte_carlo(SPEC, 3000, chunk_size=1000, dataset=root, **KW)
    (tmp_path / "file").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("x")
    for bad, rule in [
        (tmp_path / "file", "is a file"),
        (tmp_path / "file" / "sub", "cannot be written"),
        (tmp_path / "full", "not empty and has no _manifest.json"),
        ("nosuch://bucket/sweep", "fsspec knows no protocol 'nosuch'"),
        ("file://host/sweep", "not one on the host 'host'"),
    ]:
        with pytest.raises(InvalidInputError, match=rule):
            monte_carlo(SPEC, 3000, chunk_size=1000, dataset=bad, **KW)
    with pytest.raises(InvalidInputError, match="continues from its folder"):
        monte_carlo(SPEC, 3000, dataset=tmp_path / "e", resume=monte_carlo(SPEC, 3000, **KW), **KW)
    with pytest.raises(InvalidInputError, match="without gradients"):
        monte_carlo(SPEC, 3000, dataset=tmp_path / "e", sensitivity=True, **KW)
    assert not (tmp_path / "e").exists()


# -- the digital engine ---------------------------------------------------------------------


def test_a_digital_dataset_holds_the_in_memory_rows_and_answers_the_same(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    n = 60
    mem = dg.monte_carlo(DIGITAL_SPEC, n, **DIGITAL_KW)
    root = tmp_path / "d"
    real = dg.sweep.run_chunk

    def stopped(sampler: Any, options: Any, start: int, stop: int) -> dict[str, Any]:
        if start >= 25:
            raise KeyboardInterrupt
        return real(sampler, options, start, stop)

    monkeypatch.setattr(dg.sweep, "run_chunk", stopped)
    cut = dg.monte_carlo(DIGITAL_SPEC, n, chunk_size=25, dataset=root, **DIGITAL_KW)
    assert isinstance(cut, cds.DigitalDatasetSweep) and cut.n_completed == 25
    monkeypatch.setattr(dg.sweep, "run_chunk", real)
    ds = dg.monte_carlo(DIGITAL_SPEC, n, chunk_size=25, dataset=root, **DIGITAL_KW)
    assert isinstance(ds, cds.DigitalDatasetSweep) and not ds.interrupted
    assert_same_table(ds.to_pandas(), reference_table(mem, tmp_path))
    assert ds.n_valid == int(np.count_nonzero(mem.valid))
    for metric in dg.METRIC_NAMES:
        q = (0.0, 0.05, 0.5, 0.95, 1.0)
        assert np.array_equal(ds.quantiles(metric, q), mem.quantiles(metric, q), equal_nan=True)
    for name in ("metrics", "status", "inputs", "completed"):
        with pytest.raises(AttributeError, match="dataset mode"):
            getattr(ds, name)
    with pytest.raises(ValueError, match="q must lie"):
        ds.quantiles("position_bound", 2.0)


def test_a_dataset_sweep_shows_itself_in_a_notebook(dataset_sweep: cds.DatasetSweep) -> None:
    html = dataset_sweep._repr_html_()
    assert "<b>Monte Carlo sweep to a dataset</b>" in html
    assert f"{dataset_sweep.n_completed:,} of {dataset_sweep.n:,} samples" in html
    assert "stopped: every sample ran" in html and dataset_sweep.stopped_by == "n"
    assert str(dataset_sweep.basin_fractions()[cs.Basin.GAMMA_R]) in html
