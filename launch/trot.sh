#!/usr/bin/env bash
# Start the whole stack — physics, estimator, planner and VTC controller as separate processes
# over iceoryx2 — for the paper's 10-s trot, headless, and print the run's summary.
# Extra arguments go to `quadvtc run` (e.g. --controller olc, --clock realtime, --compare).
set -euo pipefail
cd "$(dirname "$0")/.."
# --all-targets and scripts/features, as scripts/test.sh builds: the same feature set, so the
# two share one build (a plain build after a test build recompiled rerun's dependencies, about
# 4 minutes). The MuJoCo engine is in: `--engine mujoco`.
scripts/install-mujoco.sh >/dev/null
read -r -a features < scripts/features
cargo build --release --workspace --all-targets --quiet "${features[@]}"
exec target/release/quadvtc run --launch launch/trot.toml "$@"
