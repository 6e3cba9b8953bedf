#!/usr/bin/env bash
# Every test: installs what the tests need (the rerun CLI, for `rerun rrd verify`), builds every
# binary (the end-to-end tests in tests/ run the real ones), then runs the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
report() { echo "scripts/test.sh: $1 after $(( $(date +%s) - start )) s"; }
trap 'report "failed"' ERR
scripts/install-rerun-cli.sh
scripts/install-robots.sh
# --all-targets: the binaries are built with the same dependency features as the tests (the
# dev-dependency proptest turns on getrandom's `std`, which would otherwise rebuild rerun's
# dependency tree a second time for the test build: +4 min on 2 cores).
cargo build --release --workspace --all-targets
report "built"
# --no-fail-fast: one failing test file does not hide the results of the others.
cargo test --release --workspace --no-fail-fast
report "every test passed"
