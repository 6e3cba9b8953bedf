#!/usr/bin/env bash
# The physics step's cost in instructions, which the host's load does not move: the in-process
# trot under valgrind's callgrind, counting only inside the engine's step function, divided by
# the ticks. A change to the engine's model or settings can be judged by this figure where the
# bench's wall times move by a quarter with the host (docs/benchmarks.md). Needs valgrind
# (e.g. `apt install valgrind`) and a release build; about 20 s per simulated 10 s with MuJoCo.
#
#   scripts/step-instructions.sh [rapier|mujoco] [quadvtc run options...]
#   scripts/step-instructions.sh mujoco --config P      # P: a config over the launch file's
set -euo pipefail
cd "$(dirname "$0")/.."
engine="${1:-mujoco}"
shift || true
case "$engine" in
  rapier) step='quadvtc_physics::sim::Simulation::step' ;;
  mujoco) step='quadvtc_physics::mujoco_world::MujocoWorld::step' ;;
  *) echo "step-instructions: engine '$engine': use rapier or mujoco" >&2; exit 2 ;;
esac
if ! command -v valgrind > /dev/null; then
  echo "step-instructions: needs valgrind (callgrind), which is not installed" >&2
  exit 2
fi
bin="${CARGO_TARGET_DIR:-target}/release/quadvtc"
if [ ! -x "$bin" ]; then
  echo "step-instructions: no $bin; build it first (README)" >&2
  exit 2
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! valgrind --tool=callgrind --callgrind-out-file="$tmp/callgrind.out" --toggle-collect="$step" \
  "$bin" run --engine "$engine" --in-process --no-record --viewer none --out "$tmp/run" "$@" \
  > "$tmp/log" 2>&1; then
  cat "$tmp/log" >&2
  exit 1
fi
instructions=$(awk '/^totals:/ {print $2}' "$tmp/callgrind.out")
ticks=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["ticks"])' "$tmp/run/physics.stats.json")
echo "$engine: $((instructions / ticks)) instructions a physics step ($ticks steps, $step)"
