# Release: the sdist and one abi3 wheel (CPython >= 3.10) per platform, each tested as installed
# (tools/test_wheel.sh: a fresh venv without cargo or rustc, the fast test tier and
# `cruise-smc reproduce`), then published to PyPI by trusted publishing when a tag v* is pushed.
# The Linux jobs run tools/build_wheels.sh, the script .ci/run runs (maturin --zig, manylinux2014,
# auditwheel show); macOS and Windows build with PyO3/maturin-action. .ci/run checks this file
# with actionlint. The tools' versions are those of tools/requirements-release.txt.
name: release

on:
  push:
    tags: ["v*"]
  pull_request:
  workflow_dispatch:

permissions:
  contents: read

env:
  MATURIN_VERSION: v1.16.0

jobs:
  linux:
    name: linux ${{ matrix.arch }} (manylinux2014) and the sdist
    runs-on: ${{ matrix.runner }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - arch: x86_64
            runner: ubuntu-24.04
          - arch: aarch64
            runner: ubuntu-24.04-arm
    steps:
      - uses: actions/checkout@v5
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - uses: dtolnay/rust-toolchain@stable
      - name: sdist, the wheel built from it, auditwheel show
        run: bash tools/build_wheels.sh dist
      - name: the installed wheel's tests
        run: bash tools/test_wheel.sh dist/cruise_smc-*.whl
      - uses: actions/upload-artifact@v6
        with:
          name: dist-linux-${{ matrix.arch }}
          # The sdist is the same on both runners: the x86_64 job uploads it.
          path: ${{ matrix.arch == 'x86_64' && 'dist/*' || 'dist/*.whl' }}
          if-no-files-found: error

  macos-windows:
    name: ${{ matrix.os }} ${{ matrix.arch }}
    runs-on: ${{ matrix.runner }}
    strategy:
      fail-fast: false
      matrix:
        include:
          - os: macos
            arch: x86_64
            runner: macos-15-intel
          - os: macos
            arch: arm64
            runner: macos-15
          - os: windows
            arch: x86_64
            runner: windows-2025
    steps:
      - uses: actions/checkout@v5
      - uses: actions/setup-python@v6
        with:
          python-version: "3.12"
      - uses: dtolnay/rust-toolchain@stable
      - name: the wheel (release profile)
        uses: PyO3/maturin-action@v1
        with:
          maturin-version: ${{ env.MATURIN_VERSION }}
          command: build
          args: --release --locked --out dist
      - name: the installed wheel's tests
        shell: bash
        run: bash tools/test_wheel.sh dist/cruise_smc-*.whl
      - uses: actions/upload-artifact@v6
        with:
          name: dist-${{ matrix.os }}-${{ matrix.arch }}
          path: dist/*.whl
          if-no-files-found: error

  publish:
    name: publish to PyPI
    if: startsWith(github.ref, 'refs/tags/v')
    needs: [linux, macos-windows]
    runs-on: ubuntu-24.04
    # The package index's trusted publisher names this workflow and this environment.
    environment: pypi
    permissions:
      id-token: write
    steps:
      - uses: actions/download-artifact@v7
        with:
          pattern: dist-*
          path: dist
          merge-multiple: true
      - name: the tag is the version of every file
        env:
          TAG: ${{ github.ref_name }}
        run: |
          version=${TAG#v}
          files=(dist/*)
          printf '%s\n' "${files[@]}"
          test "${#files[@]}" -eq 6
          for f in "${files[@]}"; do
              case "$(basename "$f")" in
                  "cruise_smc-$version.tar.gz" | "cruise_smc-$version-cp310-abi3-"*.whl) ;;
                  *) echo "$f is not version $version"; exit 1 ;;
              esac
          done
      - uses: pypa/gh-action-pypi-publish@release/v1
