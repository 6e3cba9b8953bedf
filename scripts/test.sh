#!/usr/bin/env bash
# Every test: installs what the tests need (the rerun CLI, for `rerun rrd verify`; the robots;
# MuJoCo), builds every
# binary (the end-to-end tests in tests/ run the real ones), then runs the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
report() { echo "scripts/test.sh: $1 after $(( $(date +%s) - start )) s"; }
trap 'report "failed"' ERR
# The format and the lints (rustfmt.toml; clippy with every warning an error, no lint allowed):
# the toolchain's components, added when rustup can and they are missing.
for tool in rustfmt clippy; do
  if ! cargo "${tool/rustfmt/fmt}" --version >/dev/null 2>&1; then
    if command -v rustup >/dev/null 2>&1; then
      rustup component add "$tool"
    else
      echo "scripts/test.sh: cargo ${tool/rustfmt/fmt} is missing and there is no rustup to add it; install the toolchain's $tool" >&2
      exit 1
    fi
  fi
done
cargo fmt --all --check
report "formatted"
scripts/install-rerun-cli.sh
scripts/install-robots.sh
scripts/install-mujoco.sh
# The MuJoCo engine and its tests are in (scripts/features: launch/trot.sh builds the same set,
# so that the two share one build).
read -r -a features < scripts/features
# --all-targets: the binaries are built with the same dependency features as the tests (the
# dev-dependency proptest turns on getrandom's `std`, which would otherwise rebuild rerun's
# dependency tree a second time for the test build: +4 min on 2 cores).
cargo build --release --workspace --all-targets "${features[@]}"
report "built"
cargo clippy --release --workspace --all-targets "${features[@]}" -- -D warnings
report "linted"
# --no-fail-fast: one failing test file does not hide the results of the others.
cargo test --release --workspace --no-fail-fast "${features[@]}"
report "every test passed"
