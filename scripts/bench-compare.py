#!/usr/bin/env python3
"""Is a build of `swarm` slower than another? Runs `swarm bench latency` of
two binaries interleaved, and the first against itself as the control.

Each round runs OLD, NEW, OLD again (the control), each with `--json`, so the
three see the same machine state in turn. Per cell (path, payload) it takes
the median over the rounds of the p50 ratio (runtime / raw, measured by each
binary against its own raw baseline in the same run) and prints a markdown
table with:

    old      median ratio of OLD
    control  median ratio of OLD's second run each round
    new      median ratio of NEW
    |c-o|    how far OLD moves against itself (the noise)
    |n-o|    how far NEW is from OLD
    ok       |n-o| <= max(|c-o|, tolerance floor) and |n-o| <= 0.05

Usage:
    scripts/bench-compare.py --old OLD_BIN --new NEW_BIN [--rounds 5]
        [--out DIR] [-- EXTRA BENCH ARGS]   (default extra: --quick --pin)

Example (the main branch's binary against this checkout's):
    git worktree add /tmp/main-tree main
    cargo build --release -p swarm-deploy --manifest-path /tmp/main-tree/Cargo.toml
    cargo build --release -p swarm-deploy
    scripts/bench-compare.py --old /tmp/main-tree/target/release/swarm \\
        --new target/release/swarm --rounds 5 --out runs/bench-compare

Exit code 0 when every cell is ok, 1 otherwise, 2 on bad arguments. Every
run is bounded (--timeout seconds, default 600).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def run_bench(binary, extra, out_json, timeout):
    cmd = [binary, "bench", "latency", *extra, "--json", out_json]
    started = time.monotonic()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          timeout=timeout, check=False)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}):\n"
                 f"{proc.stderr.decode(errors='replace')}")
    with open(out_json, encoding="utf-8") as f:
        report = json.load(f)
    cells = {}
    for row in report["results"]:
        if row.get("ratio_p50") is not None:
            cells[(row["path"], row["payload"])] = row["ratio_p50"]
    return cells, time.monotonic() - started


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--old", required=True, help="the reference swarm binary")
    p.add_argument("--new", required=True, help="the swarm binary under test")
    p.add_argument("--rounds", type=int, default=5, help="rounds (>= 1)")
    p.add_argument("--out", default="runs/bench-compare", help="folder for every run's JSON")
    p.add_argument("--timeout", type=float, default=600, help="seconds per bench run")
    p.add_argument("--floor", type=float, default=0.0,
                   help="noise allowance added to |c-o| (default 0)")
    p.add_argument("extra", nargs="*", help="arguments for `swarm bench latency`")
    a = p.parse_args()
    if a.rounds < 1:
        p.error("--rounds must be at least 1")
    for b in (a.old, a.new):
        if not os.access(b, os.X_OK):
            p.error(f"{b} is not an executable")
    extra = a.extra or ["--quick", "--pin"]
    os.makedirs(a.out, exist_ok=True)

    runs = {"old": [], "control": [], "new": []}
    for r in range(1, a.rounds + 1):
        for label, binary in (("old", a.old), ("new", a.new), ("control", a.old)):
            cells, secs = run_bench(binary, extra, os.path.join(a.out, f"{label}-{r}.json"),
                                    a.timeout)
            runs[label].append(cells)
            print(f"round {r}/{a.rounds}: {label} done in {secs:.0f} s", file=sys.stderr)

    keys = sorted(set().union(*(c.keys() for c in runs["old"])),
                  key=lambda k: (k[0], k[1]))
    print("| path | payload | old | control | new | \\|c-o\\| | \\|n-o\\| | ok |")
    print("|---|---:|---:|---:|---:|---:|---:|---|")
    all_ok = True
    table = []
    for key in keys:
        med = {}
        for label, cells in runs.items():
            values = [c[key] for c in cells if key in c]
            med[label] = statistics.median(values) if values else float("nan")
        # The ratios carry 3 decimals: compare at that precision.
        noise = round(abs(med["control"] - med["old"]), 3)
        diff = round(abs(med["new"] - med["old"]), 3)
        ok = diff <= noise + a.floor and diff <= 0.05
        all_ok &= ok
        table.append({"path": key[0], "payload": key[1], **med, "noise": noise,
                      "diff": diff, "ok": ok})
        print(f"| {key[0]} | {key[1]} | {med['old']:.3f} | {med['control']:.3f} | "
              f"{med['new']:.3f} | {noise:.3f} | {diff:.3f} | {'yes' if ok else 'NO'} |")
    with open(os.path.join(a.out, "compare.json"), "w", encoding="utf-8") as f:
        json.dump({"rounds": a.rounds, "extra": extra, "cells": table}, f, indent=2)
        f.write("\n")
    sys.exit(0 if all_ok else 1)


if __name__ == "__main__":
    main()
