#!/usr/bin/env bash
# Every test: installs what the tests need (the rerun CLI, for `rerun rrd verify`), builds every
# binary (the end-to-end tests in tests/ run the real ones), then runs the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-rerun-cli.sh
cargo build --release --workspace
cargo test --release --workspace
