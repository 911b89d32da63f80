#!/usr/bin/env bash
# The Debian packages the build and the tests need, each installed only when it is missing
# (on this kind of machine all of them are there, and this takes a moment): python3-venv for
# the rclpy peer venv, nftables for the lossy-link tests, and OpenSSL's headers and command
# for DDS Security. Called by tests/run_all.sh, and by .ci/run before clippy (the `security`
# feature's openssl-sys needs the headers to build at all).
set -euo pipefail

# python3 with venv + pip is on this kind of machine; on a bare Debian, install it.
if ! python3 -c 'import venv, ensurepip' >/dev/null 2>&1; then
  echo "install_deps: installing python3-venv (Debian)" >&2
  apt-get update -qq && apt-get install -y -qq python3-venv python3-pip >/dev/null
fi
# The lossy-link tests drop packets with nftables (tests/tests/link_faults.rs).
if ! command -v nft >/dev/null 2>&1; then
  echo "install_deps: installing nftables (Debian)" >&2
  apt-get install -y -qq nftables >/dev/null 2>&1 || {
    apt-get update -qq && apt-get install -y -qq nftables >/dev/null
  }
fi

# DDS Security (rustdds's `security` feature, README "A secured domain") links the system
# OpenSSL (openssl-sys: headers and pkg-config), and tests/tests/security.rs makes its
# keystores with the openssl command (launch_scripts/keystore.sh).
if ! pkg-config --exists openssl 2>/dev/null || ! command -v openssl >/dev/null 2>&1; then
  echo "install_deps: installing libssl-dev, pkg-config and openssl (Debian)" >&2
  apt-get install -y -qq libssl-dev pkg-config openssl >/dev/null 2>&1 || {
    apt-get update -qq && apt-get install -y -qq libssl-dev pkg-config openssl >/dev/null
  }
fi
