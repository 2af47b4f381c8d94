#!/usr/bin/env bash
# Sets up what the tests need beyond cargo, then prints the variables to
# export. Idempotent: a second run only checks.
#
# - .venv/: a Python virtual environment with the independent readers the
#   tests check our files and protocols with (the `mcap` reader with
#   protobuf support and Foxglove's schemas, `jsonschema`, `websockets`),
#   pinned in scripts/requirements-test.txt, and `eclipse-zenoh`, the stock
#   zenoh client the mTLS test tries the deployment's router with.
# - Chromium and Node.js (Debian's `chromium`, `nodejs` and `npm` packages,
#   installed with apt-get when missing and running as root) and
#   deploy/tests/browser/node_modules: playwright-core, pinned in its
#   package-lock.json, which drives Debian's Chromium (it downloads no
#   browser) for the web console's browser test.
# - systemd-analyze (Debian's `systemd`), which verifies the generated
#   systemd units.
#
# Everything on stdout is an `export` line (it is eval'ed); progress and
# errors go to stderr.
#
# Usage: eval "$(bash scripts/test-setup.sh)"
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
venv="$root/.venv"
req="$root/scripts/requirements-test.txt"
stamp="$venv/.requirements"

if ! command -v python3 >/dev/null; then
  echo "test-setup: python3 is missing (the tests' independent MCAP and WebSocket checks need it)" >&2
  exit 1
fi
if [ ! -x "$venv/bin/python" ] || ! cmp -s "$req" "$stamp"; then
  echo "test-setup: creating $venv from $req" >&2
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$req" >&2
  cp "$req" "$stamp"
fi
"$venv/bin/python" -c "import mcap, mcap_protobuf, foxglove_schemas_protobuf, jsonschema, websockets, zenoh" >&2
echo "export SWARM_PYTHON=$venv/bin/python"

# apt-get install of Debian packages when a command is missing: as root only,
# else fail naming the package (a test that needs it fails, never skips).
need_debian() {
  local cmd=$1 pkg=$2
  command -v "$cmd" >/dev/null && return 0
  if [ "$(id -u)" -ne 0 ]; then
    echo "test-setup: $cmd is missing: install Debian's $pkg package (apt-get install $pkg) as root" >&2
    exit 1
  fi
  echo "test-setup: installing Debian's $pkg for $cmd" >&2
  if [ -z "${apt_updated:-}" ]; then
    apt-get update -q >&2
    apt_updated=1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$pkg" >&2
  command -v "$cmd" >/dev/null || { echo "test-setup: $pkg installed no $cmd" >&2; exit 1; }
}

chromium=/usr/bin/chromium
if [ ! -x "$chromium" ]; then
  need_debian chromium chromium
  [ -x "$chromium" ] || { echo "test-setup: Debian's chromium did not install $chromium" >&2; exit 1; }
fi
need_debian node nodejs
need_debian npm npm
# systemd's own unit reader, for the units `swarm systemd` writes.
need_debian systemd-analyze systemd
browser="$root/deploy/tests/browser"
lock="$browser/package-lock.json"
browser_stamp="$browser/node_modules/.package-lock.stamp"
if [ ! -d "$browser/node_modules" ] || ! cmp -s "$lock" "$browser_stamp"; then
  echo "test-setup: npm ci in $browser (playwright-core from $lock; no browser download)" >&2
  (cd "$browser" && npm ci --no-audit --no-fund >&2)
  cp "$lock" "$browser_stamp"
fi
(cd "$browser" && node -e "import('playwright-core')" >&2)
echo "export SWARM_CHROMIUM=$chromium"
echo "export SWARM_BROWSER_DIR=$browser"
