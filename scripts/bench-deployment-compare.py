#!/usr/bin/env python3
"""Does a build of `swarm` deliver robot states to the station slower than
another? Runs `swarm bench deployment --quick` (the paper scenario as a real
multi-process deployment, 10 s) of two binaries interleaved, and the first
again as the control, and compares the agent-to-station p50.

Each round runs OLD, NEW, then OLD again (the control); odd rounds run NEW
first, so neither side always follows the other. It prints every run's p50
and the medians over the rounds with the ratios new/old (the target:
<= 1.05) and control/old (how far OLD moves against itself: the noise).

Usage:
    scripts/bench-deployment-compare.py --old OLD_BIN --new NEW_BIN
        [--rounds 10] [--out DIR] [--timeout 300]

Example (the main branch's binary against this checkout's):
    git worktree add /tmp/main-tree main
    cargo build --release -p swarm-deploy --manifest-path /tmp/main-tree/Cargo.toml
    cargo build --release -p swarm-deploy
    scripts/bench-deployment-compare.py --old /tmp/main-tree/target/release/swarm \\
        --new target/release/swarm --rounds 10

Exit code 0 when new/old <= 1.05, 1 otherwise, 2 on bad arguments. Every run
is bounded (--timeout seconds).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

TARGET = 1.05


def p50_of(exe, path, timeout):
    """One `swarm bench deployment --quick` of `exe`; its agent-to-station p50 (µs)."""
    subprocess.run([exe, "bench", "deployment", "--quick", "--json", path], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout)
    with open(path) as f:
        return json.load(f)["deployment"]["agent_to_station"]["p50_us"]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--old", required=True, help="the reference swarm binary")
    p.add_argument("--new", required=True, help="the swarm binary under test")
    p.add_argument("--rounds", type=int, default=10, help="rounds (>= 1)")
    p.add_argument("--out", default="runs/bench-deployment-compare",
                   help="folder for every run's JSON")
    p.add_argument("--timeout", type=float, default=300, help="seconds per run")
    a = p.parse_args()
    for exe in (a.old, a.new):
        if not os.access(exe, os.X_OK):
            p.error(f"{exe}: not an executable file")
    if a.rounds < 1:
        p.error("--rounds must be at least 1")
    os.makedirs(a.out, exist_ok=True)
    runs = {"old": [], "new": [], "control": []}
    for r in range(a.rounds):
        order = [("old", a.old), ("new", a.new)]
        if r % 2:
            order.reverse()
        for side, exe in order + [("control", a.old)]:
            started = time.monotonic()
            p50 = p50_of(exe, os.path.join(a.out, f"{side}-{r}.json"), a.timeout)
            runs[side].append(p50)
            took = time.monotonic() - started
            print(f"round {r + 1}/{a.rounds} {side}: agent->station p50 {p50:.1f} us "
                  f"({took:.0f} s)", flush=True)
    old, new, control = (statistics.median(runs[k]) for k in ("old", "new", "control"))
    print(f"median p50: old {old:.1f} us, new {new:.1f} us, control {control:.1f} us")
    print(f"new/old {new / old:.3f} (target <= {TARGET}), control/old {control / old:.3f}")
    return 0 if new / old <= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
