#!/usr/bin/env bash
# The README's test command: sets up what the tests need (scripts/test-setup.sh),
# then runs the workspace's tests. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."
eval "$(bash scripts/test-setup.sh)"
exec cargo test --workspace "$@"
