#!/usr/bin/env bash
# Run the test suite on Blender lines at once, each in its own process with its own log, and report
# every line's result; fails if any line fails.
#   scripts/test.sh [LINE ...]          (default: 5.0 4.5; TESTS= narrows the selection, default tests)
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

lines=("$@")
[ ${#lines[@]} -eq 0 ] && lines=(5.0 4.5)
tests="${TESTS:-tests}"
logs="${TEST_LOGS:-$root/out}"   # (the README test runs it into a folder of its own)
mkdir -p "$logs"
venvs=()
for line in "${lines[@]}"; do   # set up first, one after the other: pip's output stays readable
  venv="$("$root/scripts/setup.sh" "$line")" || { echo "test: could not set up Blender $line" >&2; exit 2; }
  venvs+=("$venv")
done
"$root/scripts/engine_setup.sh" || { echo "test: could not set up the engine tests' browser and packages" >&2; exit 2; }
pids=()
start=$(date +%s)
for i in "${!lines[@]}"; do
  line="${lines[$i]}"
  ( cd "$root" && exec "${venvs[$i]}/bin/python" -m pytest -q --durations=30 $tests ) > "$logs/test-$line.log" 2>&1 &
  pids+=($!)
done
status=0
results=()
for i in "${!lines[@]}"; do
  if wait "${pids[$i]}"; then results+=("Blender ${lines[$i]}: passed"); else results+=("Blender ${lines[$i]}: FAILED"); status=1; fi
done
for i in "${!lines[@]}"; do
  echo "== Blender ${lines[$i]} =="
  cat "$logs/test-${lines[$i]}.log"
done
echo "== both lines in $(( $(date +%s) - start )) s =="
printf '%s\n' "${results[@]}"
exit $status
