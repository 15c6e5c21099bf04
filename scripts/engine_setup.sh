#!/usr/bin/env bash
# Install what the engine tests need (tests/test_engine.py; never the extension): Debian's chromium
# and node, and engines/three's npm packages exactly as package-lock.json pins them.
#   scripts/engine_setup.sh
# Fails if any of them cannot be installed: the test run then fails, it never skips those tests.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
engine="$root/engines/three"
chromium="${CHROMIUM:-/usr/bin/chromium}"

apt_install() {   # as root, or through sudo without a password
  local run=()
  if [ "$(id -u)" -ne 0 ]; then
    sudo -n true 2>/dev/null || { echo "engine_setup: need root (or sudo) to install $*" >&2; exit 2; }
    run=(sudo -n)
  fi
  "${run[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >&2
  "${run[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >&2
}

missing=()
[ -x "$chromium" ] || missing+=(chromium)
command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1 || missing+=(nodejs npm)
if [ ${#missing[@]} -gt 0 ]; then
  echo "engine_setup: installing ${missing[*]} from the distribution's packages" >&2
  apt_install "${missing[@]}"
fi
[ -x "$chromium" ] || { echo "engine_setup: $chromium is still missing" >&2; exit 2; }

# npm ci only when the lock file changed since the last install (its hash is the marker)
want="$(sha256sum "$engine/package-lock.json" | cut -d' ' -f1)"
marker="$engine/node_modules/.pelt-ready"
if [ ! -f "$marker" ] || [ "$(cat "$marker")" != "$want" ]; then
  echo "engine_setup: npm ci in $engine" >&2
  (cd "$engine" && npm ci --no-audit --no-fund --loglevel=error >&2)
  echo "$want" > "$marker"
fi
