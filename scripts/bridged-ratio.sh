#!/usr/bin/env bash
# The bridged path's ratio over its raw legs across several full runs of
# `swarm bench latency --paths bridged`: prints every run's ratio p50 per
# payload (with the load average before and after the run) and the median
# over the runs. A command a person runs on an otherwise quiet machine; not
# part of CI (it takes about 10 minutes a run on 2 cores).
#
#   bash scripts/bridged-ratio.sh [SWARM_BINARY] [RUNS] [-- EXTRA BENCH FLAGS]
#   (defaults: target/release/swarm, 5; e.g. `-- --samples 20000 --payloads 64`)
#
# Every run's JSON is kept in a temporary directory named at the end.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
swarm=${1:-$root/target/release/swarm}
runs=${2:-5}
shift $(($# < 2 ? $# : 2))
[ "${1:-}" = "--" ] && shift
[ -x "$swarm" ] || {
  echo "no swarm binary at $swarm (cargo build --release -p swarm-deploy)" >&2
  exit 2
}
out=$(mktemp -d /tmp/bridged-ratio.XXXXXX)
for i in $(seq 1 "$runs"); do
  before=$(cut -d' ' -f1-3 /proc/loadavg)
  "$swarm" bench latency --paths bridged --json "$out/run$i.json" "$@" >/dev/null 2>"$out/run$i.err" ||
    { echo "run $i failed:" >&2; tail -n 5 "$out/run$i.err" >&2; exit 1; }
  after=$(cut -d' ' -f1-3 /proc/loadavg)
  echo "$before" >"$out/run$i.load"
  echo "$after" >>"$out/run$i.load"
done
python3 - "$out" "$runs" <<'EOF'
import json, statistics, sys
out, runs = sys.argv[1], int(sys.argv[2])
by_payload = {}
print("| run | load before / after | payload | p50 µs | raw legs p50 µs (2 x iceoryx2 + zenoh) | ratio p50 |")
print("|---|---|---:|---:|---:|---:|")
for i in range(1, runs + 1):
    rows = json.load(open(f"{out}/run{i}.json"))["results"]
    before, after = open(f"{out}/run{i}.load").read().split("\n")[:2]
    for r in rows:
        legs = r["raw_legs"]
        by_payload.setdefault(r["payload"], []).append(r["ratio_p50"])
        print(f"| {i} | {before} / {after} | {r['payload']} | {r['p50_us']:.2f} | "
              f"{r['raw_p50_us']:.2f} (2 x {legs['iceoryx2_event_p50_us']:.2f} + "
              f"{legs['zenoh_p50_us']:.2f}) | {r['ratio_p50']:.3f} |")
print()
print("| payload | ratio p50 per run | median |")
print("|---:|---|---:|")
for p, rs in by_payload.items():
    print(f"| {p} | {', '.join(f'{r:.3f}' for r in rs)} | {statistics.median(rs):.3f} |")
print(f"\n(JSON of every run in {out})")
EOF
