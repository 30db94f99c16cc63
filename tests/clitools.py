"""Helpers of the command-line tests (``tests/cli/``, ``tests/reproduce/``): the installed
script, a run of ``python -m cruise_smc.cli``, the PNG check, the one-line error check, a
character device safe to write into (:func:`device`)."""

from __future__ import annotations

import os
import shutil
import stat
import struct
import subprocess
import sys
from pathlib import Path

import pytest

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURES = (
    "fig7_torsional.png",
    "fig8_phase_plane.png",
    "fig2b_basins.png",
    "fig11_tracking.png",
    "fig4_robot.png",
    "fig5_robot_phase.png",
    "fig9_digital.png",
    "fig10_digital_phase.png",
    "fig11_digital_tracking.png",
    "digital_sweep.png",
)


def script() -> str:
    """The installed ``cruise-smc`` console script of this environment."""
    found = shutil.which("cruise-smc", path=str(Path(sys.executable).parent))
    assert found is not None, "the cruise-smc script is not installed (pip install -e .)"
    return found


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cruise_smc.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        check=False,
    )


def assert_png(path: Path, min_side: int = 200) -> None:
    """A non-empty PNG: signature, an IHDR chunk with a real size, and some content."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width >= min_side and height >= min_side, (width, height)
    assert len(data) > 10_000, (path, len(data))


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("cruise-smc: error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


#: The exact sweep config of the sweep tests (5000 samples, three uncertain inputs).
CONFIG = """
n = 5000
seed = 11
method = "random"

[inputs]
x1 = {uniform = [-2, 2]}
x2 = 0.0
b = {relative = 0.3, nominal = 2.427}
alpha = {normal = [4.854, 0.2]}
beta = 1.0

[run]
t_end = 10.0
settle_tol = 0.01
"""

#: The digital sweep config of the sweep tests (48 samples, a Latin hypercube).
DIGITAL_CONFIG = """
engine = "digital"
n = 48
seed = 7
method = "lhs"

[inputs]
x1 = 0.5
x2 = 1.5
b = 2.427
alpha = 4.854
beta = 1.0
period = {uniform = [1e-3, 8e-3]}
coulomb = {uniform = [0.0, 0.2]}
counts_per_rev = 16000
noise_std = 1e-4
observer = "discrete"

[run]
t_end = 4.0
gain = [122.57, 3450.0]
window = 0.4
chunk_size = 10
"""


def device(tmp_path: Path, name: str) -> Path:
    """A character device to write into: ``/dev/NAME`` (``null`` or ``full``) for a user who
    cannot replace it, else (root) a node of the same device made in ``tmp_path``, so that a
    writer that replaced its output by a regular file would replace only that node, never the
    machine's ``/dev/NAME``. Skips the test where neither is possible."""
    system = Path("/dev") / name
    if not (system.exists() and stat.S_ISCHR(os.stat(system).st_mode)):
        pytest.skip(f"no character device {system}")
    if not os.access(system.parent, os.W_OK):
        return system  # /dev cannot be changed by this user
    own = tmp_path / f"dev-{name}"
    try:
        os.mknod(own, 0o666 | stat.S_IFCHR, os.stat(system).st_rdev)
        with open(own, "wb"):
            pass  # a mount without devices (nodev) refuses to open it
    except OSError as exc:
        pytest.skip(f"cannot make a device node like {system} in {tmp_path}: {exc}")
    return own
