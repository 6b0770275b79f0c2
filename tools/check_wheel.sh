#!/usr/bin/env bash
# Build the wheel and install it into a fresh virtual environment (outside the
# checkout), then check that the assets load, the namespaced packages resolve to
# the wheel, nothing is installed under the generic top-level names, and
# `pals run` works from another directory.
#
# Two things are not redone each time: pip does not byte-compile the dependencies
# (`--no-compile`: half the install time; Python compiles what it imports), and the
# numba kernels the checkout has already compiled (`__pycache__/*.nbi|*.nbc`, e.g. by
# the test run before this in .ci/run) are copied next to the installed sources.
# numba takes such an entry only when its stamp, the hash of every kernel source
# (pals_mj/_kernel_cache.py, relative paths and contents), matches the installed
# files, so a wheel with other or missing kernel sources still compiles from scratch.
# PALS_WHEEL_COLD=1 skips the copy (a cold install, as a user gets it).
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
.venv/bin/python -m build --wheel --outdir "$work/dist" . >/dev/null
whl=$(ls "$work"/dist/pals_mj-*.whl)
python3 -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --no-compile "$whl"
root=$PWD
cd "$work"
if [ "${PALS_WHEEL_COLD:-0}" != "1" ]; then
  pkg=$("$work/venv/bin/python" -c "import os, pals_mj; print(os.path.dirname(pals_mj.__file__))")
  n=0
  for src in pals_mj controllers roads; do
    case $src in pals_mj) dst=$pkg ;; *) dst=$pkg/$src ;; esac
    while IFS= read -r f; do
      rel=${f#"$root/$src/"}
      mkdir -p "$dst/$(dirname "$rel")"
      cp -p "$f" "$dst/$rel"
      n=$((n + 1))
    done < <(find "$root/$src" -path '*/__pycache__/*' \( -name '*.nbi' -o -name '*.nbc' \) 2>/dev/null)
  done
  echo "wheel: $n numba cache files from the checkout (taken only where the kernel stamp matches)"
fi
"$work/venv/bin/python" - <<'PY'
import importlib.util, pathlib, sys, zipfile, glob
whl = glob.glob("dist/pals_mj-*.whl")[0]
names = zipfile.ZipFile(whl).namelist()
top = {n.split("/")[0] for n in names if not n.endswith(".dist-info/") }
bad = top - {"pals_mj"} - {n for n in top if n.endswith(".dist-info")}
assert not bad, f"wheel installs unexpected top-level names: {sorted(bad)}"
assert "pals_mj/assets/suv_pals.xml" in names, "car model missing from the wheel"
for mod in ("pals_mj.controllers", "pals_mj.roads", "pals_mj.assets"):
    spec = importlib.util.find_spec(mod)
    assert spec and "site-packages" in spec.origin, (mod, spec and spec.origin)
for generic in ("controllers", "roads", "assets"):
    assert importlib.util.find_spec(generic) is None, f"top-level {generic!r} is importable"
from pals_mj.vehicle.model import asset_path, load_model
from pals_mj.vehicle.mjcf import build_mjcf
assert asset_path("suv_pals.xml").read_text() == build_mjcf()
load_model()
print("wheel: contents and imports ok")
PY
"$work/venv/bin/pals" run --road bump --duration 1 --out "$work/run" --quiet
test -s "$work/run/metrics.json"
echo "wheel: pals run from the installed wheel ok"
