#!/usr/bin/env bash
# README's test command: installs what the tests need (the rclpy peer venv from PyPI),
# builds every node once in release, then runs every test of the workspace against those
# binaries, with cargo-nextest where it is installed (it is on this kind of machine: every
# test its own process, test binaries in parallel, limits in .config/nextest.toml), else
# with `cargo test`. Usage: tests/run_all.sh [extra args for the test runner]
# (PIONEER_TEST_RUNNER=cargo forces `cargo test`).
set -euo pipefail
cd "$(dirname "$0")/.."

# The Debian packages the build and the tests need (each installed only when missing).
tests/install_deps.sh
tests/peer/setup_venv.sh

echo "run_all: building the workspace (release)" >&2
cargo build --release --workspace --bins --locked
if [ "${PIONEER_TEST_RUNNER:-}" != cargo ] && cargo nextest --version >/dev/null 2>&1; then
  echo "run_all: running the tests (cargo-nextest)" >&2
  cargo nextest run --release --workspace --locked --no-fail-fast "$@"
  # nextest does not run doctests (pioneer_params's declare_params! example is one).
  echo "run_all: running the doctests" >&2
  cargo test --release --workspace --locked --doc
else
  echo "run_all: running the tests (cargo test)" >&2
  cargo test --release --workspace --locked --no-fail-fast "$@"
fi
