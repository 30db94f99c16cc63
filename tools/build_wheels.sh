#!/usr/bin/env bash
# Build the Linux release artifacts of this machine's architecture into dist/ (or the folder $1):
#   1. the sdist (maturin sdist);
#   2. from that sdist, unpacked (so the sdist is what builds), one abi3 wheel for CPython >= 3.10,
#      tagged manylinux2014 (manylinux_2_17): maturin --zig links against glibc 2.17 whatever the
#      host's glibc is, with the release profile of the workspace (LTO, one codegen unit);
#   3. auditwheel show on it (tools/check_wheel.py): no external shared library, and the tag the
#      wheel claims is the one auditwheel finds it earns.
# Needs cargo and python3 (>= 3.10) on PATH. The pinned tools (tools/requirements-release.txt) go
# into target/release-tools, the build's cargo files into target/wheel (kept between runs).
# .ci/run runs it on x86_64, .github/workflows/release.yml on x86_64 and aarch64 runners.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=$(mkdir -p "${1:-dist}" && cd "${1:-dist}" && pwd)
tools=$root/target/release-tools

python3 -m venv "$tools"
"$tools/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r tools/requirements-release.txt
# maturin finds zig as `python -m ziglang` of the first python on PATH.
export PATH="$tools/bin:$PATH"

rm -f "$out"/cruise_smc-*.tar.gz "$out"/cruise_smc-*.whl
maturin sdist --out "$out"
sdist=$(ls "$out"/cruise_smc-*.tar.gz)

unpacked=$(mktemp -d)
trap 'rm -rf "$unpacked"' EXIT
tar -xzf "$sdist" -C "$unpacked"
start=$SECONDS
# Not --locked: the sdist's workspace leaves out the benches crate, so cargo drops its entries from
# the sdist's Cargo.lock; the crates the wheel is built from keep their locked versions.
(
    cd "$unpacked"/cruise_smc-*
    CARGO_TARGET_DIR="$root/target/wheel" \
        maturin build --release --zig --compatibility manylinux2014 --out "$out"
)
printf 'wheel build (release profile, from the sdist): %d s\n' $((SECONDS - start))

wheel=$(ls "$out"/cruise_smc-*.whl)
python tools/check_wheel.py "$wheel"
ls -l "$out"
