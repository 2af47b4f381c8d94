#!/usr/bin/env bash
# Sets up what the tests need beyond cargo, then prints the variables to
# export. Idempotent: a second run only checks.
#
# - .venv/: a Python virtual environment with the independent readers the
#   tests check our files and protocols with (the `mcap` reader with
#   protobuf support and Foxglove's schemas, `jsonschema`, `websockets`),
#   pinned in scripts/requirements-test.txt.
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
"$venv/bin/python" -c "import mcap, mcap_protobuf, foxglove_schemas_protobuf, jsonschema, websockets" >&2
echo "export SWARM_PYTHON=$venv/bin/python"
