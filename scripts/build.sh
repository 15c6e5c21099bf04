#!/usr/bin/env bash
# Validate the source tree, build dist/pelt-<version>.zip with Blender's own extension tool, validate the zip.
#   scripts/build.sh [5.0|4.5] [OUTPUT_DIR]
set -euo pipefail
line="${1:-5.0}"
root="$(cd "$(dirname "$0")/.." && pwd)"
out="${2:-$root/dist}"
venv="$("$root/scripts/setup.sh" "$line")"
tool="$("$venv/bin/python" -c 'import sys, glob, os; print(next(f for p in sys.path for f in glob.glob(os.path.join(p, "bpy", "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py"))))')"
mkdir -p "$out"
"$venv/bin/python" "$tool" validate "$root"
"$venv/bin/python" "$tool" build --source-dir "$root" --output-dir "$out"
version="$(sed -n 's/^version *= *"\(.*\)"/\1/p' "$root/blender_manifest.toml")"
"$venv/bin/python" "$tool" validate "$out/pelt-$version.zip"
echo "$out/pelt-$version.zip"
