#!/usr/bin/env bash
# Supply-chain audit of the dependency tree, offline: cargo-deny's advisories,
# bans, licenses and sources checks (policy in deny.toml) against the dated
# RustSec snapshot committed in supply-chain/, plus the feature check that keeps
# deny.toml's one advisory exception true. Exits non-zero on any finding that
# deny.toml does not allow.
#
# Needs: git, python3, a populated or reachable crates.io cache for
# `cargo fetch --locked`; crates.io once to install cargo-deny if it is missing.
# Usage: bash scripts/deny.sh
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

deny_version=0.22.2
# The dated snapshot is committed (supply-chain/README.md says what it is and
# how to replace it), so a fresh clone audits offline with nothing beside it.
bundle="$root/supply-chain/advisory-db-2026-08-21.bundle"

# The pinned version, so a newer cargo-deny's new lints cannot change the
# verdict on an unchanged tree.
if [ "$(cargo deny --version 2>/dev/null || true)" != "cargo-deny $deny_version" ]; then
  echo "deny: installing cargo-deny $deny_version" >&2
  cargo install --locked --version "=$deny_version" cargo-deny
fi

if [ ! -f "$bundle" ]; then
  echo "deny: advisory snapshot $bundle is missing" >&2
  exit 1
fi

# The snapshot is cloned fresh each run (it is small) into the target
# directory: nothing is committed, and a clone left by an older snapshot cannot
# be used by mistake. The folder name is the one cargo-deny derives from its
# default database URL, so deny.toml keeps the default `db-urls`.
target_dir=$(cargo metadata --locked --offline --no-deps --format-version 1 |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')
export SWARM_DENY_DB_ROOT="$target_dir/deny-advisory-dbs"
rm -rf "$SWARM_DENY_DB_ROOT"
mkdir -p "$SWARM_DENY_DB_ROOT"
git -c init.defaultBranch=main clone --quiet "$bundle" \
  "$SWARM_DENY_DB_ROOT/advisory-db-3157b0e258782691"
# cargo-deny judges staleness by the clone's file times, which a fresh clone
# always passes; the snapshot's own date is what a reader of the log needs.
snap_date=$(git -C "$SWARM_DENY_DB_ROOT/advisory-db-3157b0e258782691" log -1 --format=%cI)
snap_age=$(( ($(date +%s) - $(date -d "$snap_date" +%s)) / 86400 ))
echo "deny: advisory snapshot of $snap_date ($snap_age days old)" >&2

# cargo-deny reads the metadata of every platform's crates, so all of them
# must be in the local cache before it runs offline.
cargo fetch --locked

# deny.toml ignores RUSTSEC-2026-0041 (lz4_flex block decompression) because
# zenoh-transport calls that code only with its `transport_compression`
# feature. Fail if that feature is on for zenoh or zenoh-transport anywhere in
# the graph, with every feature of every workspace crate enabled (a superset of
# any build we make).
cargo metadata --locked --offline --all-features --format-version 1 | python3 -c '
import json, sys

meta = json.load(sys.stdin)
names = {p["id"]: (p["name"], p["version"]) for p in meta["packages"]}
bad = [
    "%s %s" % names[node["id"]]
    for node in meta["resolve"]["nodes"]
    if names[node["id"]][0] in ("zenoh", "zenoh-transport")
    and "transport_compression" in node["features"]
]
if bad:
    sys.exit(
        "deny: transport_compression is enabled on %s; it compiles the lz4_flex block "
        "decompression that deny.toml excuses (RUSTSEC-2026-0041): turn it off or drop "
        "the exception once lz4_flex >= 0.11.6" % ", ".join(bad)
    )
print("deny: zenoh transport_compression is off (lz4_flex decompression not compiled)",
      file=sys.stderr)
'

cargo deny --offline --locked check --show-stats advisories bans licenses sources
