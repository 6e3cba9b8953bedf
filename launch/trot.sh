#!/usr/bin/env bash
# Start the whole stack — physics, estimator, planner and VTC controller as separate processes
# over iceoryx2 — for the paper's 10-s trot, headless, and print the run's summary.
# Extra arguments go to `quadvtc run` (e.g. --controller olc, --clock realtime, --compare).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --quiet
exec target/release/quadvtc run --launch launch/trot.toml "$@"
