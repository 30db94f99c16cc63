#!/usr/bin/env bash
# Test a built wheel as a user without Rust has it:
#   - a fresh venv (target/wheel-test-venv, or $2) with no cargo or rustc on PATH, the wheel (not
#     the source tree) installed with its test extra, every package from a binary wheel;
#   - cruise_smc imported from that venv's site-packages, never from python/ (checked here and by
#     tests/conftest.py under CRUISE_SMC_INSTALLED_WHEEL=1, which also skips the tests marked
#     source_tree: those read the repository's files rather than the package);
#   - the fast test tier (pytest -m "not slow") against it, then `cruise-smc reproduce`;
#   - the wheel's size and the cold `import cruise_smc` time (tools/wheel_facts.py).
# Usage: bash tools/test_wheel.sh dist/cruise_smc-VERSION-cp310-abi3-PLATFORM.whl [VENV]
# Run by .ci/run after tools/build_wheels.sh, and by each job of .github/workflows/release.yml.
set -euo pipefail
cd "$(dirname "$0")/.."
wheel=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
venv=${2:-target/wheel-test-venv}
mkdir -p "$venv"
venv=$(cd "$venv" && pwd)
# Windows (Git Bash on the release workflow's runner) names its interpreter python, not python3.
python=python3
[[ ${OS:-} == Windows_NT ]] && python=python
python=$(command -v "$python")

# PATH without any folder that holds cargo or rustc (rustup's shims included).
path=
IFS=: read -ra dirs <<<"$PATH"
for dir in "${dirs[@]}"; do
    for tool in cargo rustc cargo.exe rustc.exe; do
        [[ -e "$dir/$tool" ]] && continue 2
    done
    path=${path:+$path:}$dir
done
export PATH=$path
unset PYTHONPATH CARGO_TARGET_DIR
if command -v cargo >/dev/null || command -v rustc >/dev/null; then
    echo "test_wheel.sh: cargo or rustc is still on PATH" >&2
    exit 1
fi

"$python" -m venv --clear "$venv"
bin=$venv/bin
[[ -d $venv/Scripts ]] && bin=$venv/Scripts
"$bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip
"$bin/python" -m pip install --quiet --disable-pip-version-check --only-binary :all: \
    "${wheel}[test]"

# Outside the checkout, so that no folder of it can shadow the installed package.
(cd "$venv" && "$bin/python" -c '
import sys, sysconfig
from pathlib import Path
import cruise_smc
where = Path(cruise_smc.__file__).resolve().parent
site = Path(sysconfig.get_paths()["purelib"]).resolve()
print(f"cruise_smc {cruise_smc.__version__} imported from {where}")
sys.exit(0 if where.parent == site else f"not from the venv site-packages {site}")
')

CRUISE_SMC_INSTALLED_WHEEL=1 "$bin/python" -m pytest -p no:cacheprovider -m "not slow" \
    --ignore=tests/browser tests

results=$(mktemp -d)
trap 'rm -rf "$results"' EXIT
"$bin/cruise-smc" reproduce --out "$results"
ls "$results"

"$bin/python" tools/wheel_facts.py "$wheel"
