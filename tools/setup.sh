#!/usr/bin/env bash
# Set up pals-mj on a fresh Debian/Ubuntu machine: system packages (offscreen EGL
# rendering, ffmpeg, chromium for the web-viewer check), a virtual environment in
# .venv, and the package with its test/dev extras. Idempotent; safe to re-run.
#
#   bash tools/setup.sh          # then: .venv/bin/pals run   /   .venv/bin/python -m pytest
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libglib2.0-0 ffmpeg chromium)
missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = "0" ]; then SUDO=""; else SUDO="sudo"; fi
  echo "setup: installing system packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
# pip's part is skipped when this pyproject.toml was already installed into this venv
# (the stamp below) and the package is still there: re-installing an installed editable
# package rebuilds it in an isolated build environment each time (~5-10 s).
# PALS_SETUP_FORCE=1 re-installs anyway.
stamp=.venv/.pals-setup-stamp
want="$(sha256sum pyproject.toml | cut -d' ' -f1) $(.venv/bin/python -c 'import sys; print(sys.version)' | head -1)"
if [ "${PALS_SETUP_FORCE:-0}" = "1" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ] \
   || ! .venv/bin/python -c "import importlib.metadata as m; m.version('pals-mj')" 2>/dev/null \
   || [ ! -x .venv/bin/pals ]; then
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q -e '.[dev]'
  echo "$want" > "$stamp"
fi
.venv/bin/rerun analytics disable >/dev/null 2>&1 || true
echo "setup: ready (.venv)"
