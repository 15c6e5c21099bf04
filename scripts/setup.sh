#!/usr/bin/env bash
# Create or repair the virtual environment for one Blender line and print its path.
#   scripts/setup.sh [5.0|4.5]     (default 5.0; 5.0 -> .venv/, 4.5 -> .venv-4.5/)
# A venv is trusted only if its marker matches the pinned requirements and its imports work;
# anything else is removed and rebuilt, so an interrupted install is never reused.
set -euo pipefail
line="${1:-5.0}"
root="$(cd "$(dirname "$0")/.." && pwd)"
req="$root/requirements/blender-$line.txt"
[ -f "$req" ] || { echo "setup: unknown Blender line '$line' (have: 5.0, 4.5)" >&2; exit 2; }
if [ "$line" = "5.0" ]; then venv="$root/.venv"; else venv="$root/.venv-$line"; fi
python="${PYTHON:-python3.11}"
command -v "$python" >/dev/null 2>&1 || python=python3

want="$(sha256sum "$req" | cut -d' ' -f1)"
check="${PELT_SETUP_CHECK:-import bpy, numpy, PIL, pytest}"   # what a usable venv must import
marker="$venv/.pelt-ready"
healthy() {
  [ -x "$venv/bin/python" ] && [ -f "$marker" ] && [ "$(cat "$marker")" = "$want" ] &&
    "$venv/bin/python" -c "$check" >/dev/null 2>&1
}
if ! healthy; then
  echo "setup: building $venv for Blender $line" >&2
  rm -rf "$venv"
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
  "$venv/bin/python" -c "$check" >/dev/null 2>&1
  echo "$want" > "$marker"   # written last: an interrupted install has no marker and is rebuilt
fi
echo "$venv"
