#!/usr/bin/env bash
# Reproduces a controller restart on a loaded machine: a 6-s real-time run with
# restart = "on-failure" on the controller, kill -9 of the controller 2 s after it appears, and
# (BURST=seconds, default 0.4) two busy loops at nice -10 starting at the kill, which starve the
# whole stack. Prints the run's fall/tilt figures and its recovery against the tests' bounds
# (assert_recovered: at most 10 mm above the start, 8° tilt after 1 s, 2° over the last second).
# Usage: scripts/restart-under-burst.sh OUT_DIR   (after a release build)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:?usage: $0 OUT_DIR}"
burst="${BURST:-0.4}"
rm -rf "$out" && mkdir -p "$out"
cat > "$out/launch.toml" <<EOT
config = "$root/assets/quadvtc.toml"
clock = "realtime"
controller = "vtc"
peer_timeout_s = 10.0
ready_timeout_s = 20.0
duration_s = 6.0
viewer = "none"
[[process]]
name = "physics"
binary = "quadvtc-physics"
fifo_priority = 50
[[process]]
name = "estimator"
binary = "quadvtc-estimator"
fifo_priority = 50
[[process]]
name = "planner"
binary = "quadvtc-planner"
fifo_priority = 50
[[process]]
name = "controller"
binary = "quadvtc-controller"
fifo_priority = 50
restart = "on-failure"
EOT
"$root/target/release/quadvtc" run --launch "$out/launch.toml" --out "$out/run" 2> "$out/launcher.err" > /dev/null &
launcher=$!
pid=""
for _ in $(seq 1 500); do pid=$(pgrep -f "quadvtc-controller.*$out/run" | head -1 || true); [ -n "$pid" ] && break; sleep 0.01; done
[ -n "$pid" ] || { echo "no controller process appeared; see $out/launcher.err" >&2; exit 1; }
sleep 2
kill -9 "$pid"
if [ "$burst" != "0" ]; then
  for _ in 1 2; do timeout "$burst" nice -n -10 sh -c 'while :; do :; done' & done
fi
wait "$launcher" || { echo "the run failed; see $out/launcher.err" >&2; exit 1; }
python3 - "$out/run" <<'PY'
import csv, json, sys
run = sys.argv[1]
s = json.load(open(f"{run}/summary.json"))
rows = [list(map(float, r[:7])) for r in list(csv.reader(open(f"{run}/truth.csv")))[1:]]
tilt = lambda r: max(abs(r[5]), abs(r[6]))
after = [r for r in rows if r[1] >= 1.0]
rise = max(r[4] for r in after) - rows[0][4]
last = max(tilt(r) for r in rows if r[1] >= rows[-1][1] - 1.0)
ok = rise <= 0.010 and max(map(tilt, after)) <= 8.0 and last <= 2.0
print(f"fell {s['fell']}, rise {rise*1e3:+.1f} mm, tilt after 1 s {max(map(tilt, after)):.2f} deg, "
      f"last second {last:.2f} deg -> {'within' if ok else 'OUTSIDE'} the recovery bounds")
PY
