#!/usr/bin/env python3
"""What the station's intervention forecast said in one run: reads the
decisions of a recording (`run.mcap` of `swarm sim` or `swarm up`, read with
the `mcap` package) and prints, per robot, when P(threshold within 5 s)
first reached LEVEL, its largest value before the robot's first HDDM alarm
(or over the run), and, for the forecast made LEAD seconds before that
alarm, the median ETA and the 80 % interval it gave.

    swarm sim deploy/scenarios/paper.toml --out /tmp/paper --no-plots
    .venv/bin/python scripts/forecast-lead.py /tmp/paper/run.mcap [--level 0.5] [--lead 1.0]
"""
import argparse, json, sys

try:
    from mcap.reader import make_reader
except ImportError:
    sys.exit("forecast-lead: the Python package `mcap` is missing (bash scripts/test-setup.sh installs it in .venv)")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording")
    ap.add_argument("--level", type=float, default=0.5, help="the P(within 5 s) that counts as a warning")
    ap.add_argument("--lead", type=float, default=1.0, help="seconds before the alarm to read the ETA at")
    a = ap.parse_args()
    robots = {}
    with open(a.recording, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.endswith("/decision"):
                d = json.loads(message.data)
                robots.setdefault(d["header"]["robot"], []).append(d)
    if not robots:
        sys.exit(f"forecast-lead: {a.recording} holds no decisions")
    for robot, ds in sorted(robots.items()):
        fired = next((d["header"]["t"] for d in ds if d["hddm_firing"]), None)
        before = [d for d in ds if fired is None or d["header"]["t"] < fired]
        p5 = [(d["p_within_5s"], d["header"]["t"]) for d in before if d["p_within_5s"] is not None]
        warned = next((t for p, t in p5 if p >= a.level), None)
        top = max(p5, default=(None, None))
        line = f"robot {robot}: HDDM alarm {'none' if fired is None else f'{fired:.2f} s'}"
        line += f"; P5 >= {a.level} first at {'never' if warned is None else f'{warned:.2f} s'}"
        if top[0] is not None:
            line += f"; largest P5 {top[0]:.2f} at {top[1]:.2f} s"
        if fired is not None:
            ahead = [d for d in before if d["forecast_t"] is not None and d["forecast_t"] <= fired - a.lead]
            if ahead and ahead[-1]["eta_p50_s"] is not None:
                f0 = ahead[-1]
                at = f0["forecast_t"]
                eta = [f0[k] for k in ("eta_p10_s", "eta_p50_s", "eta_p90_s")]
                shown = ["-" if e is None else f"{at + e:.2f}" for e in eta]
                line += f"; forecast at {at:.2f} s: alarm at {shown[1]} s (80 %: {shown[0]} to {shown[2]})"
        print(line)


if __name__ == "__main__":
    main()
