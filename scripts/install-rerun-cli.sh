#!/usr/bin/env bash
# Installs the rerun viewer/CLI matching the SDK the viewer process is built with (0.36.3):
# the `rerun` command opens recordings (`rerun runs/<id>/run.rrd`) and the tests use
# `rerun rrd verify` on them. PyPI's rerun-sdk wheel carries the native binary (~545 MB).
set -euo pipefail
want="0.36.3"
if command -v rerun >/dev/null 2>&1 && CI=1 rerun --version 2>/dev/null | grep -q "rerun-cli $want"; then
  echo "rerun $want already installed: $(command -v rerun)"
  exit 0
fi
python3 -m pip install --quiet "rerun-sdk==$want"
# pyenv installs need their shims refreshed before the new command is found.
command -v pyenv >/dev/null 2>&1 && pyenv rehash || true
CI=1 rerun --version
