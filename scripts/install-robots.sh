#!/usr/bin/env bash
# Installs the third-party robots the tests walk: the URDFs (and foot meshes) of Go1, A1, Go2,
# Solo-12, ANYmal C, HyQ, Laikago, B1 and ANYmal B from example-robot-data 6.0.0 (PyPI, BSD-3),
# into .robots/ (not tracked).
set -euo pipefail
cd "$(dirname "$0")/.."
want="6.0.0"
dest=".robots/example-robot-data-$want"
# The marker names the robots it holds: an install of fewer is done again.
robots="go1 a1 go2 solo anymal_c_simple hyq laikago b1 anymal_b_simple"
if [ -f "$dest/.complete" ] && [ "$(cat "$dest/.complete")" = "$robots" ]; then
  echo "example-robot-data $want already in $dest"
  exit 0
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python3 -m pip download --quiet --no-deps --dest "$tmp" "example-robot-data==$want"
python3 - "$tmp" "$dest" $robots <<'PY'
import glob, os, sys, zipfile
tmp, dest, names = sys.argv[1], sys.argv[2], sys.argv[3:]
wheel = glob.glob(os.path.join(tmp, "example_robot_data-*.whl"))[0]
prefix = "cmeel.prefix/share/example-robot-data/"
keep = [prefix + f"robots/{name}_description/" for name in names]
with zipfile.ZipFile(wheel) as z:
    members = [m for m in z.namelist() if any(m.startswith(k) for k in keep)]
    for m in members:
        target = os.path.join(dest, "example-robot-data", m[len(prefix):])
        os.makedirs(os.path.dirname(target), exist_ok=True)
        with z.open(m) as src, open(target, "wb") as out:
            out.write(src.read())
print(f"example-robot-data: {len(members)} files into {dest}")
PY
echo "$robots" > "$dest/.complete"
