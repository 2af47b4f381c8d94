#!/usr/bin/env bash
# Does `swarm clean` (which `swarm up` runs first) break a process that is
# starting on the same domain? Starts N recorders, each on its own domain,
# and races each with `swarm clean` on that domain in a tight loop for
# 300 ms; counts the recorders that fail, with their errors.
#
#   bash scripts/clean-race.sh [SWARM_BINARY] [N]
#   (defaults: target/debug/swarm, 40; about half a second per recorder)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
swarm=${1:-$root/target/debug/swarm}
n=${2:-40}
scenario=$root/deploy/scenarios/paper.toml
[ -x "$swarm" ] || { echo "no swarm binary at $swarm (cargo build -p swarm-deploy)" >&2; exit 2; }
work=$(mktemp -d)
domain=race$$
trap '"$swarm" clean --domain "$domain" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
fails=0
for i in $(seq 1 "$n"); do
  "$swarm" record "$scenario" --domain "$domain" --duration 0.4 --out "$work/r.mcap" \
    2>"$work/r.err" &
  recorder=$!
  until_ns=$(( $(date +%s%N) + 300000000 ))
  while [ "$(date +%s%N)" -lt "$until_ns" ]; do
    "$swarm" clean --domain "$domain" >/dev/null 2>&1 || true
  done
  if ! wait "$recorder"; then
    fails=$((fails + 1))
    echo "run $i: $(tail -n 1 "$work/r.err")"
  fi
  "$swarm" clean --domain "$domain" >/dev/null 2>&1 || true
  [ $((i % 10)) -eq 0 ] && echo "$i of $n done, $fails failed" >&2
done
echo "recorders that failed while swarm clean raced them: $fails of $n"
