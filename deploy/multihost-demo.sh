#!/usr/bin/env bash
# Runs the paper scenario across three simulated hosts on this machine, or
# benchmarks the cross-host latency on them.
#
#   deploy/multihost-demo.sh --out DIR [--speed X] [--scenario FILE] [--cut-b AT:FOR]
#                            [--kill-bridge-b AT] [--tcp] [--outsider CMD]
#                            [--shards [--kill-shard-a AT [--restart-a] | --stall-shard-a AT:FOR]]
#   deploy/multihost-demo.sh --bench --out DIR [--quick] [--scenario FILE]
#   deploy/multihost-demo.sh --bench-scale --out DIR -- SCALE-ARGS...
#
# hostA (robots 1, 2), hostB (robot 3) and hostC (station, operator, zenoh
# router) are network namespaces joined by veth pairs to a Linux bridge on
# 10.213.77.0/24 (deploy/hosts/demo.toml). A network namespace alone shares
# /dev/shm and /tmp/iceoryx2, so each host also gets its own mount namespace
# with private tmpfs there: the hosts can meet only through zenoh.
# Demo: every host runs its share (`swarm up --host`). The station's run
# folder is written to DIR, each host's logs and summary to
# DIR/hosts/<host>. --cut-b AT:FOR takes hostB's link down AT seconds
# (wall) after the start for FOR seconds. --kill-bridge-b AT SIGKILLs
# hostB's bridge AT seconds (wall) after the start; hostB then runs with
# `--restart on-failure`, so its launcher starts the bridge again. The demo runs under mutual TLS
# with access control (deploy/hosts/demo-mtls.toml, copied with fresh
# certificates from `swarm certs` to DIR/security); --tcp runs plain TCP
# (deploy/hosts/demo.toml) instead. --outsider CMD runs CMD (bash -c) one
# second after the start in a fourth namespace, 10.213.77.9, that runs no
# part of the deployment, with SWARM_DEMO_CERTS (the certificates' folder)
# and SWARM_DEMO_ROUTER (hostC's endpoint) set; its output goes to
# DIR/hosts/outsider.log, and the demo fails if it fails or runs over 60 s.
# --shards runs the station as two shards over plain TCP
# (deploy/hosts/demo-shards.toml): `west` on hostA (robots 1-2) and `east`
# on hostC (robot 3, standby for west), each writing its host's run folder;
# at the end `swarm merge` makes DIR the one run folder of all three robots
# (summary.json, events.csv, trajectory.csv, each row with its shard) and
# keeps each shard's own folder whole in DIR/shards/west and
# DIR/shards/east (hostB's and the launchers' logs stay in DIR/hosts).
# --kill-shard-a AT SIGKILLs hostA's station shard AT seconds (wall) after
# the start: hostA's agents go on, east takes their robots over, and
# hostA's launcher ending non-zero for its dead shard is expected (said,
# not a failure of the demo); west's folder is then its uncommitted
# .partial, merged as an incomplete shard. With --restart-a hostA runs
# with `--restart on-failure` instead: its launcher starts the shard again,
# which resumes from hostA's recording, and east hands robots 1-2 back once
# it is heard (if east had taken them over: a shard back within 1 s is
# never lost); hostA then ends 0. --stall-shard-a AT:FOR stops
# hostA's shard (SIGSTOP) AT seconds (wall) after the start and continues
# it (SIGCONT) FOR seconds later: east takes robots 1-2 over once west is
# silent for 1 s and hands them back as soon as west is heard again; west
# then supervises them to the end (counting the samples it missed while
# stopped as gaps), and the merge takes their entries from west.
# --bench: hostA and hostC each get one idle anchor process instead, and
# `swarm bench hosts --enter hostA=PID --enter hostC=PID --out DIR` (run
# here, in the root namespace) starts the bridges and every sender and
# receiver inside the hosts with nsenter: robot-on-hostA to station-on-hostC
# latency through both bridges beside raw iceoryx2 on hostA + raw zenoh
# A to C + raw iceoryx2 on hostC, and the bridged path again through a
# second pair of bridges under mutual TLS with access control (the demo's
# mTLS manifest with the router on port 7449, fresh certificates in
# DIR.tls), interleaved, in DIR/bench.json (--quick: 3 short rounds).
# --bench-scale: every host gets an idle anchor process, and `swarm bench
# scale --enter hostA=PID --enter hostB=PID --enter hostC=PID --keep DIR
# --json DIR/scale.json SCALE-ARGS` (run here) starts `swarm up --deployment
# --host` of each size in every host at once; SCALE-ARGS name the manifests
# and sizes, e.g. `-- --deployment deploy/hosts/demo-shards.toml --sizes 256
# --rate 100 --robots-per-process 32` (see `swarm bench scale --help`).
# Every namespace, link and process this script makes is removed on exit,
# also on failure or Ctrl-C. Needs root and iproute2. Uses $SWARM (default:
# target/release/swarm, else target/debug/swarm).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
out="" speed=1 scenario="$root/deploy/scenarios/paper.toml" cut="" kill_bridge="" bench="" quick="" tcp="" outsider="" shards="" kill_shard="" stall_shard="" restart_a=""
bench_scale="" scale_args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --speed) speed="$2"; shift 2 ;;
    --scenario) scenario="$2"; shift 2 ;;
    --cut-b) cut="$2"; shift 2 ;;
    --kill-bridge-b) kill_bridge="$2"; shift 2 ;;
    --bench) bench=1; shift ;;
    --quick) quick=1; shift ;;
    --tcp) tcp=1; shift ;;
    --outsider) outsider="$2"; shift 2 ;;
    --shards) shards=1; tcp=1; shift ;;
    --kill-shard-a) kill_shard="$2"; shift 2 ;;
    --stall-shard-a) stall_shard="$2"; shift 2 ;;
    --restart-a) restart_a=1; shift ;;
    --bench-scale) bench_scale=1; shift ;;
    --) shift; scale_args=("$@"); break ;;
    -h|--help) sed -n '2,/^set -euo/{/^set -euo/!p}' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "multihost-demo: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || { echo "multihost-demo: --out DIR is required" >&2; exit 2; }
if [ -n "$bench_scale" ]; then
  [ -z "$bench$cut$kill_bridge$quick$tcp$outsider$shards$kill_shard$stall_shard$restart_a" ] && [ "$speed" = 1 ] || { echo "multihost-demo: --bench-scale takes only --out and, after --, the arguments of swarm bench scale" >&2; exit 2; }
  [ ${#scale_args[@]} -gt 0 ] || { echo "multihost-demo: --bench-scale needs, after --, at least --deployment FILE (see swarm bench scale --help)" >&2; exit 2; }
elif [ ${#scale_args[@]} -gt 0 ]; then
  echo "multihost-demo: arguments after -- are for --bench-scale" >&2; exit 2
fi
if [ -n "$bench" ]; then
  [ -z "$cut$kill_bridge" ] && [ "$speed" = 1 ] && [ -z "$tcp$outsider" ] || { echo "multihost-demo: --speed, --cut-b, --kill-bridge-b, --tcp and --outsider are for the demo, not --bench (which measures TCP and mTLS side by side)" >&2; exit 2; }
else
  [ -z "$quick" ] || { echo "multihost-demo: --quick needs --bench" >&2; exit 2; }
fi
[ -z "$kill_shard$stall_shard" ] || [ -n "$shards" ] || { echo "multihost-demo: --kill-shard-a and --stall-shard-a need --shards" >&2; exit 2; }
[ -z "$kill_shard" ] || [ -z "$stall_shard" ] || { echo "multihost-demo: --kill-shard-a or --stall-shard-a, not both" >&2; exit 2; }
[ -z "$restart_a" ] || [ -n "$kill_shard" ] || { echo "multihost-demo: --restart-a needs --kill-shard-a" >&2; exit 2; }
[ -z "$stall_shard" ] || [[ "$stall_shard" =~ ^[0-9]+(\.[0-9]+)?:[0-9]+(\.[0-9]+)?$ ]] || { echo "multihost-demo: --stall-shard-a takes AT:FOR in seconds, e.g. 8:3 (got $stall_shard)" >&2; exit 2; }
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
[ -n "$shards" ] && manifest="$root/deploy/hosts/demo-shards.toml"
mkdir -p "$(dirname "$out")"
out="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
[ -e "$out" ] && { echo "multihost-demo: $out exists" >&2; exit 2; }

tag="sw$$"                      # unique per run: parallel demos never share a name
br="br$tag"
hosts=(hostA hostB hostC)
[ -n "$outsider" ] && hosts+=(hostX)
declare -A addr=([hostA]=10.213.77.1 [hostB]=10.213.77.2 [hostC]=10.213.77.3 [hostX]=10.213.77.9)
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

# Runs CMD... in host $1: its network namespace, and a mount namespace of
# its own with private tmpfs on the iceoryx2 and swarm-hddm paths. Call it
# only in the background (`in_host h CMD... &`): every step execs, the
# background subshell too, so $! is CMD's pid.
in_host() {
  local h="$1"; shift
  exec ip netns exec "$tag$h" unshare --mount --propagation private bash -c '
    set -e
    for d in /dev/shm /tmp/iceoryx2 /tmp/swarm-hddm; do mkdir -p "$d"; mount -t tmpfs tmpfs "$d"; done
    exec "$@"' _ "$@"
}

# Starts an idle anchor process in each host $@ (its namespaces held open for
# `swarm bench ... --enter`), waits until each is ready, and sets `enter`.
anchors() {
  enter=()
  local h
  for h in "$@"; do
    in_host "$h" sleep infinity &
    pids[$h]=$!
    enter+=(--enter "$h=${pids[$h]}")
  done
  # An anchor is ready once its mounts are made and it became `sleep`.
  for h in "$@"; do
    for _ in $(seq 100); do
      [ "$(cat "/proc/${pids[$h]}/comm" 2>/dev/null)" = sleep ] && break
      kill -0 "${pids[$h]}" 2>/dev/null || { echo "multihost-demo: the anchor of $h died" >&2; exit 1; }
      sleep 0.05
    done
    [ "$(cat "/proc/${pids[$h]}/comm" 2>/dev/null)" = sleep ] || { echo "multihost-demo: the anchor of $h did not start" >&2; exit 1; }
  done
}

if [ -n "$bench_scale" ]; then
  anchors hostA hostB hostC
  status=0
  mkdir -p "$out"
  "$swarm" bench scale "${enter[@]}" --keep "$out" --json "$out/scale.json" "${scale_args[@]}" || status=$?
  [ $status = 0 ] && echo "multihost-demo: scale bench in $out" >&2
  exit $status
fi

if [ -n "$bench" ]; then
  anchors hostA hostC
  # The TLS bridges: the router on 7449 (7447 is the TCP bridges', 7448 the raw zenoh leg's).
  tls="$out.tls"
  mkdir -p "$tls"
  sed 's/:7447"/:7449"/g' "$root/deploy/hosts/demo-mtls.toml" >"$tls/manifest.toml"
  "$swarm" certs --deployment "$tls/manifest.toml" --out "$tls/certs" >&2
  status=0
  "$swarm" bench hosts "${enter[@]}" --out "$out" --scenario "$scenario" --deployment "$manifest" \
    --tls-deployment "$tls/manifest.toml" ${quick:+--quick} || status=$?
  [ $status = 0 ] && echo "multihost-demo: bench in $out" >&2
  exit $status
fi

mkdir -p "$out.hosts"
if [ -z "$tcp" ]; then
  # The mTLS manifest beside fresh certificates (its paths are relative).
  security="$out.hosts/security"
  mkdir -p "$security"
  cp "$root/deploy/hosts/demo-mtls.toml" "$security/manifest.toml"
  manifest="$security/manifest.toml"
  "$swarm" certs --deployment "$manifest" --out "$security/certs" >&2
fi
start=$(( $(date +%s%N) + 6000000000 ))
for h in hostA hostB hostC; do
  # With shards DIR is their merge (below), so hostC writes beside the others.
  if [ "$h" = hostC ] && [ -z "$shards" ]; then dir="$out"; else dir="$out.hosts/$h"; fi
  restart=()
  [ "$h" = hostB ] && [ -n "$kill_bridge" ] && restart=(--restart on-failure)
  [ "$h" = hostA ] && [ -n "$restart_a" ] && restart=(--restart on-failure)
  in_host "$h" "$swarm" up "$scenario" --deployment "$manifest" --host "$h" \
      --start-at "$start" --speed "$speed" --domain demo --out "$dir" "${restart[@]}" \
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

# Sends signal $5 to host $1's child role $2 (its launcher is ${pids[$1]}:
# in_host execs) $3 seconds (wall) after the start; $4 names it for people.
# Prints the child's pid.
signal_child_at() {
  local h="$1" role="$2" at="$3" what="$4" signal="$5" now child
  now=$(date +%s%N)
  sleep "$(awk -v s="$start" -v n="$now" -v a="$at" 'BEGIN { d = (s - n) / 1e9 + a; print (d > 0 ? d : 0) }')"
  child=$(pgrep -P "${pids[$h]}" -f " $role " | head -n 1)
  [ -n "$child" ] || { echo "multihost-demo: $h has no $what to signal" >&2; exit 1; }
  kill "-$signal" "$child"
  echo "$child"
}

if [ -n "$kill_bridge" ]; then
  child=$(signal_child_at hostB bridge "$kill_bridge" bridge KILL)
  echo "multihost-demo: hostB bridge (pid $child) killed" >&2
fi
if [ -n "$kill_shard" ]; then
  child=$(signal_child_at hostA station "$kill_shard" "station shard" KILL)
  echo "multihost-demo: hostA station shard (pid $child) killed" >&2
fi
if [ -n "$stall_shard" ]; then
  child=$(signal_child_at hostA station "${stall_shard%%:*}" "station shard" STOP)
  echo "multihost-demo: hostA station shard (pid $child) stopped" >&2
  sleep "${stall_shard##*:}"
  kill -CONT "$child"
  echo "multihost-demo: hostA station shard (pid $child) continued after ${stall_shard##*:} s" >&2
fi

if [ -n "$outsider" ]; then
  now=$(date +%s%N)
  sleep "$(awk -v s="$start" -v n="$now" 'BEGIN { d = (s - n) / 1e9 + 1; print (d > 0 ? d : 0) }')"
  echo "multihost-demo: outsider starts" >&2
  SWARM_DEMO_CERTS="${security:-}/certs" SWARM_DEMO_ROUTER="tls/${addr[hostC]}:7447" \
    ip netns exec "${tag}hostX" timeout -s KILL 60 bash -c "$outsider" \
    >"$out.hosts/outsider.log" 2>&1 &
  pids[hostX]=$!
fi

status=0
for h in "${!pids[@]}"; do
  if wait "${pids[$h]}"; then :; else
    code=$?
    if [ "$h" = hostA ] && [ -n "$kill_shard" ] && [ -z "$restart_a" ]; then
      echo "multihost-demo: hostA ended $code for its killed shard, as expected" >&2
      unset "pids[$h]"
      continue
    fi
    status=1
    log="$out.hosts/$h.launcher.log"
    [ "$h" = hostX ] && log="$out.hosts/outsider.log"
    echo "multihost-demo: $h failed (exit $code); see $log" >&2
    # Its last lines too: a test's run folder is gone once it reports.
    [ -f "$log" ] && tail -n 25 "$log" | sed "s/^/  $h| /" >&2
  fi
  unset "pids[$h]"
done
if [ -n "$shards" ]; then
  # The merge copies each shard's folder whole into DIR/shards/<name>, so
  # only then are the originals left out of DIR/hosts.
  if "$swarm" merge --deployment "$manifest" --out "$out" \
      west="$out.hosts/hostA" east="$out.hosts/hostC"; then
    rm -rf "$out.hosts/hostA" "$out.hosts/hostA.partial" "$out.hosts/hostC" "$out.hosts/hostC.partial"
  else
    status=1
    echo "multihost-demo: merging the shards' run folders failed; they are in $out.hosts" >&2
  fi
fi
[ -d "$out" ] && { mkdir -p "$out/hosts"; cp -r "$out.hosts/." "$out/hosts/"; rm -rf "$out.hosts"; }
[ $status = 0 ] && echo "multihost-demo: run in $out" >&2
exit $status
