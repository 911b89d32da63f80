#!/usr/bin/env bash
# README's test command: installs what the tests need (the rclpy peer venv from PyPI),
# builds every node once in release, then runs every test of the workspace against those
# binaries, with cargo-nextest where it is installed (it is on this kind of machine: every
# test its own process, test binaries in parallel, limits in .config/nextest.toml), else
# with `cargo test`. Usage: tests/run_all.sh [extra args for the test runner]
# (PIONEER_TEST_RUNNER=cargo forces `cargo test`).
set -euo pipefail
cd "$(dirname "$0")/.."

# python3 with venv + pip is on this kind of machine; on a bare Debian, install it.
if ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  echo "run_all: installing python3-venv (Debian)" >&2
  apt-get update -qq && apt-get install -y -qq python3-venv python3-pip >/dev/null
fi
tests/peer/setup_venv.sh
# The lossy-link tests drop packets with nftables (tests/tests/link_faults.rs).
if ! command -v nft >/dev/null 2>&1; then
  echo "run_all: installing nftables (Debian)" >&2
  apt-get install -y -qq nftables >/dev/null 2>&1 || {
    apt-get update -qq && apt-get install -y -qq nftables >/dev/null
  }
fi

# DDS Security (rustdds's `security` feature, README "A secured domain") links the system
# OpenSSL (openssl-sys: headers and pkg-config), and tests/tests/security.rs makes its
# keystores with the openssl command (launch_scripts/keystore.sh).
if ! pkg-config --exists openssl 2>/dev/null || ! command -v openssl >/dev/null 2>&1; then
  echo "run_all: installing libssl-dev, pkg-config and openssl (Debian)" >&2
  apt-get install -y -qq libssl-dev pkg-config openssl >/dev/null 2>&1 || {
    apt-get update -qq && apt-get install -y -qq libssl-dev pkg-config openssl >/dev/null
  }
fi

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
