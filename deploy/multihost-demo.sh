#!/usr/bin/env bash
# Runs the paper scenario across three simulated hosts on this machine.
#
#   deploy/multihost-demo.sh --out DIR [--speed X] [--scenario FILE] [--cut-b AT:FOR]
#
# hostA (robots 1, 2), hostB (robot 3) and hostC (station, operator, zenoh
# router) are network namespaces joined by veth pairs to a Linux bridge on
# 10.213.77.0/24 (deploy/hosts/demo.toml). A network namespace alone shares
# /dev/shm and /tmp/iceoryx2, so each host also gets its own mount namespace
# with private tmpfs there: the hosts can meet only through zenoh.
# The station's run folder is written to DIR, each host's logs and summary
# to DIR/hosts/<host>. --cut-b AT:FOR takes hostB's link down AT seconds
# (wall) after the start for FOR seconds.
# Every namespace, link and process this script makes is removed on exit,
# also on failure or Ctrl-C. Needs root and iproute2. Uses $SWARM (default:
# target/release/swarm, else target/debug/swarm).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
out="" speed=1 scenario="$root/deploy/scenarios/paper.toml" cut=""
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --speed) speed="$2"; shift 2 ;;
    --scenario) scenario="$2"; shift 2 ;;
    --cut-b) cut="$2"; shift 2 ;;
    -h|--help) sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "multihost-demo: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "multihost-demo: --out DIR is required" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "multihost-demo: needs root (network namespaces)" >&2; exit 2; }
command -v ip >/dev/null || { echo "multihost-demo: needs iproute2 (apt-get install -y iproute2)" >&2; exit 2; }
swarm="${SWARM:-}"
if [ -z "$swarm" ]; then
  for b in "$root/target/release/swarm" "$root/target/debug/swarm"; do
    [ -x "$b" ] && { swarm="$b"; break; }
  done
fi
[ -x "${swarm:-}" ] || { echo "multihost-demo: no swarm binary: cargo build --release -p swarm-deploy, or set SWARM" >&2; exit 2; }
manifest="$root/deploy/hosts/demo.toml"
mkdir -p "$(dirname "$out")"
out="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
[ -e "$out" ] && { echo "multihost-demo: $out exists" >&2; exit 2; }

tag="sw$$"                      # unique per run: parallel demos never share a name
br="br$tag"
hosts=(hostA hostB hostC)
declare -A addr=([hostA]=10.213.77.1 [hostB]=10.213.77.2 [hostC]=10.213.77.3)
declare -A pids=()

cleanup() {
  local code=$?
  trap - EXIT INT TERM
  for h in "${!pids[@]}"; do kill -INT "${pids[$h]}" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for h in "${!pids[@]}"; do kill -0 "${pids[$h]}" 2>/dev/null && alive=1; done
    [ $alive = 0 ] && break
    sleep 0.1
  done
  for h in "${!pids[@]}"; do kill -KILL "${pids[$h]}" 2>/dev/null || true; done
  for h in "${hosts[@]}"; do
    # Anything still running in the namespace goes too.
    for p in $(ip netns pids "$tag$h" 2>/dev/null); do kill -KILL "$p" 2>/dev/null || true; done
    ip netns del "$tag$h" 2>/dev/null || true
    ip link del "v$tag${h: -1}" 2>/dev/null || true
  done
  ip link del "$br" 2>/dev/null || true
  exit $code
}
trap cleanup EXIT
trap 'exit 130' INT TERM

ip link add "$br" type bridge
ip link set "$br" up
for h in "${hosts[@]}"; do
  ns="$tag$h" v="v$tag${h: -1}"
  ip netns add "$ns"
  ip link add "$v" type veth peer name "${v}p"
  ip link set "${v}p" netns "$ns"
  ip link set "$v" master "$br" up
  ip netns exec "$ns" ip link set lo up
  ip netns exec "$ns" ip addr add "${addr[$h]}/24" dev "${v}p"
  ip netns exec "$ns" ip link set "${v}p" up
done

start=$(( $(date +%s%N) + 6000000000 ))
mkdir -p "$out.hosts"
for h in "${hosts[@]}"; do
  if [ "$h" = hostC ]; then dir="$out"; else dir="$out.hosts/$h"; fi
  ip netns exec "$tag$h" unshare --mount --propagation private bash -c '
    set -e
    for d in /dev/shm /tmp/iceoryx2 /tmp/swarm-hddm; do mkdir -p "$d"; mount -t tmpfs tmpfs "$d"; done
    exec "$@"' _ "$swarm" up "$scenario" --deployment "$manifest" --host "$h" \
      --start-at "$start" --speed "$speed" --domain demo --out "$dir" \
      >"$out.hosts/$h.launcher.log" 2>&1 &
  pids[$h]=$!
done

if [ -n "$cut" ]; then
  at="${cut%%:*}" for="${cut##*:}"
  now=$(date +%s%N)
  sleep "$(awk -v s="$start" -v n="$now" -v a="$at" 'BEGIN { d = (s - n) / 1e9 + a; print (d > 0 ? d : 0) }')"
  echo "multihost-demo: hostB link down for ${for} s" >&2
  ip netns exec "${tag}hostB" ip link set "v${tag}Bp" down
  sleep "$for"
  ip netns exec "${tag}hostB" ip link set "v${tag}Bp" up
  echo "multihost-demo: hostB link up" >&2
fi

status=0
for h in "${hosts[@]}"; do
  if wait "${pids[$h]}"; then :; else
    code=$?; status=1
    echo "multihost-demo: $h failed (exit $code); see $out.hosts/$h.launcher.log" >&2
  fi
  unset "pids[$h]"
done
[ -d "$out" ] && { mkdir -p "$out/hosts"; cp -r "$out.hosts/." "$out/hosts/"; rm -rf "$out.hosts"; }
[ $status = 0 ] && echo "multihost-demo: run in $out" >&2
exit $status
