"""A sweep in a Jupyter kernel, as a notebook runs it: a kernel interrupt (the notebook's stop
button, sent here with ``jupyter_client``) keeps exactly what ran, as Ctrl-C does, the result
shows itself as HTML, and resuming it ends bit-identical to an uninterrupted sweep."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import pytest

jupyter_client = pytest.importorskip("jupyter_client")

pytestmark = pytest.mark.slow

SETUP = """
import json, warnings
import numpy as np
from cruise_smc.montecarlo import Uniform, relative, monte_carlo
warnings.simplefilter("ignore")  # tqdm.auto without ipywidgets says so once
SPEC = {"x1": Uniform(-2, 2), "x2": Uniform(-2, 2), "b": relative(2.427, 0.2), "alpha": 4.854,
        "beta": 1.0}
RUN = dict(seed=5, t_end=1e6, max_events=20000, chunk_size=128)
"""


@pytest.fixture
def kernel() -> Iterator[Any]:
    km, kc = jupyter_client.manager.start_new_kernel(kernel_name="python3")
    try:
        yield km, kc
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)


def _run(kc: Any, code: str, timeout: float = 120.0) -> tuple[dict[str, Any], list[Any]]:
    """Execute ``code``; its reply and the iopub messages it caused."""
    msg_id = kc.execute(code)
    out: list[Any] = []
    while True:
        msg = kc.get_iopub_msg(timeout=timeout)
        if msg["parent_header"].get("msg_id") != msg_id:
            continue
        out.append(msg)
        if msg["msg_type"] == "status" and msg["content"]["execution_state"] == "idle":
            break
    reply = kc.get_shell_msg(timeout=timeout)
    return reply["content"], out


def _stdout(messages: list[Any]) -> str:
    return "".join(
        m["content"]["text"]
        for m in messages
        if m["msg_type"] == "stream" and m["content"]["name"] == "stdout"
    )


def test_a_kernel_interrupt_keeps_exactly_what_ran(kernel: Any) -> None:
    km, kc = kernel
    reply, _ = _run(kc, SETUP)
    assert reply["status"] == "ok", reply
    msg_id = kc.execute('print("started", flush=True)\nr = monte_carlo(SPEC, 3000, **RUN)\nr')
    while True:  # wait for the sweep to start, then press "stop"
        msg = kc.get_iopub_msg(timeout=120)
        if (
            msg["parent_header"].get("msg_id") == msg_id
            and msg["msg_type"] == "stream"
            and "started" in msg["content"]["text"]
        ):
            break
    time.sleep(1.5)
    km.interrupt_kernel()
    html = None
    while True:
        msg = kc.get_iopub_msg(timeout=120)
        if msg["parent_header"].get("msg_id") != msg_id:
            continue
        if msg["msg_type"] == "execute_result":
            html = msg["content"]["data"].get("text/html")
        if msg["msg_type"] == "status" and msg["content"]["execution_state"] == "idle":
            break
    reply = kc.get_shell_msg(timeout=120)["content"]
    # The call returned its partial result: no KeyboardInterrupt in the cell.
    assert reply["status"] == "ok", reply
    assert html is not None and "stopped: interrupted" in html and "of 3,000 samples" in html
    reply, out = _run(
        kc,
        "full = monte_carlo(SPEC, 3000, **RUN, progress=False)\n"
        "done = monte_carlo(SPEC, 3000, **RUN, progress=False, resume=r)\n"
        "print(json.dumps({'stopped_by': r.stopped_by, 'ran': r.n_completed,"
        " 'not_run': int(np.count_nonzero(r.outcomes.status == 255)),"
        " 'same': all(np.array_equal(a, getattr(full.outcomes, k), equal_nan=True)"
        "             for k, a in done.outcomes.arrays()),"
        " 'kept': all(np.array_equal(a[r.completed], getattr(full.outcomes, k)[r.completed],"
        "                            equal_nan=True) for k, a in r.outcomes.arrays())}))",
    )
    assert reply["status"] == "ok", reply
    got = json.loads(_stdout(out).strip().splitlines()[-1])
    assert got["stopped_by"] == "interrupt"
    assert 0 < got["ran"] < 3000 and got["not_run"] == 3000 - got["ran"]
    assert got["kept"] is True  # what ran equals the same samples run uninterrupted
    assert got["same"] is True  # and the resumed sweep equals the uninterrupted one
