#!/usr/bin/env bash
# Installs MuJoCo 3.17.0, the library the physics crate's `mujoco` feature links (mujoco-rs
# 7.0.0+mj-3.17.0 binds exactly that version), from PyPI's `mujoco==3.17.0` wheel: the wheel
# carries `libmujoco.so.3.17.0`. Only the library is unpacked, into `.mujoco/lib/`, with the
# `libmujoco.so` link the linker looks for; `.cargo/config.toml` points MUJOCO_DYNAMIC_LINK_DIR
# there and the build scripts write it into the binaries' run path. Nothing is downloaded from
# anywhere but PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."
want="3.17.0"
lib=".mujoco/lib"
if [ -f "$lib/libmujoco.so.$want" ] && [ -L "$lib/libmujoco.so" ]; then
  echo "MuJoCo $want already installed: $lib/libmujoco.so.$want"
  exit 0
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The wheel for CPython 3.11 on manylinux x86-64, whatever python runs pip: only its library is used.
python3 -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.11 \
  --platform manylinux_2_28_x86_64 --dest "$tmp" "mujoco==$want"
wheel=$(ls "$tmp"/mujoco-"$want"-*.whl)
python3 - "$wheel" "$tmp/unpacked" <<'PY'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z:
    z.extract("mujoco/libmujoco.so.3.17.0", sys.argv[2])
PY
mkdir -p "$lib"
mv "$tmp/unpacked/mujoco/libmujoco.so.$want" "$lib/"
ln -sf "libmujoco.so.$want" "$lib/libmujoco.so"
echo "MuJoCo $want installed: $lib/libmujoco.so.$want"
