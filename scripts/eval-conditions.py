#!/usr/bin/env python3
"""The study across conditions: runs `swarm eval` once per gust strength
(0, 0.05, 0.1, 0.2 m/s at a time constant of TAU) and per position noise
(1, 2, 5 cm), each on the same trials (same family, seed and count), and
prints every trigger's median delay at a 5 % false-alarm rate (interpolated
along its sweep) per condition, then tests the hypothesis declared before
the runs: for gusts of 0.1 m/s or more, the HDDM's delay at 5 % false
alarms is lower than the best speed rule's (the baseline on true velocity,
the only speed rule the study has so far).

    python3 scripts/eval-conditions.py --swarm target/release/swarm [--trials 1000] [--seed 1] [--tau 1] [--gusts-only]

Each study writes its folder under --out (default: a temporary one).
"""
import argparse, json, os, subprocess, sys, tempfile, time

GUSTS = [0.0, 0.05, 0.1, 0.2]
NOISES = [0.01, 0.02, 0.05]
FALSE_ALARMS = 0.05


def delay_at(sweeps, trigger, rate):
    for curve in sweeps:
        if curve["trigger"] == trigger:
            for d in curve["delay_at_false_alarms"]:
                if abs(d["rate"] - rate) < 1e-9:
                    return d["delay_p50"]
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--swarm", required=True, help="the swarm binary (a release build is ~10x faster)")
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tau", type=float, default=1.0, help="the gusts' correlation time (s)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", help="folder for the studies (default: a temporary one)")
    ap.add_argument("--gusts-only", action="store_true", help="skip the position-noise studies")
    a = ap.parse_args()
    out = a.out or tempfile.mkdtemp(prefix="eval-conditions-")
    os.makedirs(out, exist_ok=True)
    conditions = [(f"gusts {g} m/s", ["--gust-sigma", str(g), "--gust-tau", str(a.tau)], g) for g in GUSTS]
    if not a.gusts_only:
        conditions += [(f"position noise {n} m", ["--position-noise", str(n)], None) for n in NOISES]
    rows = []
    for i, (name, extra, gust) in enumerate(conditions):
        folder = os.path.join(out, f"c{i}")
        started = time.time()
        cmd = [a.swarm, "eval", "--family", "local-minima", "--trials", str(a.trials), "--seed", str(a.seed),
               "--jobs", str(a.jobs), "--no-plots", "--force", "--out", folder] + extra
        print(f"[{i + 1}/{len(conditions)}] {name} ...", file=sys.stderr, flush=True)
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            sys.exit(f"eval-conditions: {' '.join(cmd)} failed:\n{done.stderr}")
        report = json.load(open(os.path.join(folder, "eval.json")))
        sweeps = json.load(open(os.path.join(folder, "sweep.json")))
        triggers = [t["trigger"] for t in report["triggers"]]
        delays = {t: delay_at(sweeps, t, FALSE_ALARMS) for t in triggers}
        rates = {t["trigger"]: t["false_alarm_rate"] for t in report["triggers"]}
        rows.append((name, gust, delays, rates, time.time() - started))
    triggers = list(rows[0][2])
    fmt = lambda x: "-" if x is None else f"{x:.2f} s"
    print(f"Median delay at {FALSE_ALARMS:.0%} false alarms (along each sweep), {a.trials} trials, seed {a.seed}:\n")
    print("| condition | " + " | ".join(triggers) + " | study |")
    print("|---|" + "---|" * (len(triggers) + 1))
    for name, _, delays, _, secs in rows:
        print(f"| {name} | " + " | ".join(fmt(delays[t]) for t in triggers) + f" | {secs:.0f} s |")
    print("\nFalse-alarm rate at the design point:\n")
    print("| condition | " + " | ".join(triggers) + " |")
    print("|---|" + "---|" * len(triggers))
    for name, _, _, rates, _ in rows:
        print(f"| {name} | " + " | ".join("-" if rates[t] is None else f"{rates[t]:.1%}" for t in triggers) + " |")
    print("\nHypothesis (declared before the runs): for gusts of 0.1 m/s or more, the HDDM's delay at "
          f"{FALSE_ALARMS:.0%} false alarms is lower than the best speed rule's.")
    for name, gust, delays, _, _ in rows:
        if gust is None or gust < 0.1:
            continue
        hddm, speed = delays.get("hddm"), delays.get("baseline")
        if hddm is None or speed is None:
            verdict = "undecided: a sweep does not reach that false-alarm rate"
        else:
            verdict = "holds" if hddm < speed else "does not hold"
        print(f"- {name}: hddm {fmt(hddm)}, baseline {fmt(speed)}: {verdict}")


if __name__ == "__main__":
    main()
