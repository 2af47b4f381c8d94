#!/usr/bin/env python3
"""The study across conditions: runs `swarm eval` once per gust strength
(0, 0.05, 0.1, 0.2 m/s at a time constant of TAU) and per position noise
(1, 2, 5 cm), each on the same trials (same family, seed and count), and
prints every closed-loop trigger's median delay at a 5 % false-alarm rate
(interpolated along its sweep) per condition, then the offline rule grid's
(`rules.json`: each rule family's 5 % operating point chosen on the design
trials, its median delay on the report trials), and tests the hypothesis
declared before the runs: for gusts of 0.1 m/s or more, the HDDM's delay at
5 % false alarms is lower than the best speed rule's (every speed rule of
the grid: reported velocity, finite differences, windowed displacement).
It draws `conditions.svg` in --out: each rule family's delay at 5 % false
alarms (report trials) against the gust strength.

    python3 scripts/eval-conditions.py --swarm target/release/swarm [--family local-minima] [--trials 1000] [--seed 1] [--tau 1] [--gusts-only]
    python3 scripts/eval-conditions.py --swarm target/release/swarm --full   # tau 0.3, 1 and 3 s: 15 studies

Each study writes its folder under --out (default: a temporary one).
"""
import argparse, json, os, subprocess, sys, tempfile, time
from xml.sax.saxutils import escape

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


def rule_delays(rules):
    """Each rule family's report-trial median delay at its 5 % point (None
    where no grid point stayed under 5 % on the design trials)."""
    out = {}
    for f in rules["families"]:
        point = next((o for o in f["operating"] if abs(o["false_alarm_rate"] - FALSE_ALARMS) < 1e-9), None)
        report = point and point.get("report")
        out[f["family"]] = report and report.get("delay_p50")
    return out


def svg_plot(path, title, xs, series):
    """A line chart of `series` ({name: [y or None per x]}) against `xs`,
    written as a standalone SVG (no plotting package needed)."""
    w, h, left, right, top, bottom = 760, 440, 70, 190, 40, 60
    ys = [y for v in series.values() for y in v if y is not None]
    ymax = max(ys + [1.0]) * 1.1
    ymin = min(ys + [0.0]) * 1.1
    xmax = max(xs) or 1.0
    px = lambda x: left + (w - left - right) * x / xmax
    py = lambda y: h - bottom - (h - top - bottom) * (y - ymin) / (ymax - ymin)
    colors = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"]
    e = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">',
         f'<rect width="{w}" height="{h}" fill="white"/>',
         f'<text x="{w / 2}" y="20" text-anchor="middle" font-size="14">{escape(title)}</text>',
         f'<line x1="{left}" y1="{h - bottom}" x2="{w - right}" y2="{h - bottom}" stroke="black"/>',
         f'<line x1="{left}" y1="{top}" x2="{left}" y2="{h - bottom}" stroke="black"/>',
         f'<text x="{(left + w - right) / 2}" y="{h - 20}" text-anchor="middle">gust deviation per axis (m/s)</text>',
         f'<text x="18" y="{(top + h - bottom) / 2}" text-anchor="middle" transform="rotate(-90 18 {(top + h - bottom) / 2})">median delay at 5% false alarms (s)</text>']
    for x in xs:
        e.append(f'<text x="{px(x)}" y="{h - bottom + 16}" text-anchor="middle">{x:g}</text>')
    for k in range(6):
        y = ymin + (ymax - ymin) * k / 5
        e.append(f'<line x1="{left - 4}" y1="{py(y)}" x2="{left}" y2="{py(y)}" stroke="black"/>')
        e.append(f'<text x="{left - 8}" y="{py(y) + 4}" text-anchor="end">{y:.1f}</text>')
    for i, (name, values) in enumerate(series.items()):
        c = colors[i % len(colors)]
        dash = "" if name.startswith("hddm") else ' stroke-dasharray="6 3"'
        run = []
        for x, y in list(zip(xs, values)) + [(None, None)]:
            if y is None:
                if len(run) > 1:
                    pts = " ".join(f"{px(a):.1f},{py(b):.1f}" for a, b in run)
                    e.append(f'<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="2"{dash}/>')
                run = []
            else:
                run.append((x, y))
                e.append(f'<circle cx="{px(x):.1f}" cy="{py(y):.1f}" r="3" fill="{c}"/>')
        ly = top + 16 * i
        e.append(f'<line x1="{w - right + 12}" y1="{ly}" x2="{w - right + 36}" y2="{ly}" stroke="{c}" stroke-width="2"{dash}/>')
        e.append(f'<text x="{w - right + 42}" y="{ly + 4}">{escape(name)}</text>')
    e.append(f'<text x="{w - right + 12}" y="{top + 16 * len(series) + 12}" font-size="10">no point: none under 5%</text>')
    e.append("</svg>")
    with open(path, "w") as f:
        f.write("\n".join(e) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--swarm", required=True, help="the swarm binary (a release build is ~10x faster)")
    ap.add_argument("--family", default="local-minima", help="the variant family (see swarm eval --help)")
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tau", type=float, default=1.0, help="the gusts' correlation time (s)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", help="folder for the studies (default: a temporary one)")
    ap.add_argument("--gusts-only", action="store_true", help="skip the position-noise studies")
    ap.add_argument("--full", action="store_true",
                    help="the full study: gusts at tau 0.3, 1 and 3 s and the position noises (15 studies)")
    a = ap.parse_args()
    if a.full and (a.gusts_only or a.tau != 1.0):
        ap.error("--full runs every time constant and the position noises: drop --tau and --gusts-only")
    out = a.out or tempfile.mkdtemp(prefix="eval-conditions-")
    os.makedirs(out, exist_ok=True)
    sets = [(0.3, True), (1.0, False), (3.0, True)] if a.full else [(a.tau, a.gusts_only)]
    started = time.time()
    cells = 0
    for tau, gusts_only in sets:
        conditions = [(f"gusts {g} m/s", ["--gust-sigma", str(g), "--gust-tau", str(tau)], g) for g in GUSTS]
        if not gusts_only:
            conditions += [(f"position noise {n} m", ["--position-noise", str(n)], None) for n in NOISES]
        rows = run_conditions(a, os.path.join(out, f"tau{tau:g}"), conditions)
        cells += len(rows)
        report(a, tau, rows, os.path.join(out, "conditions.svg" if len(sets) == 1 or tau == 1.0
                                          else f"conditions-tau{tau:g}.svg"))
    print(f"\n{cells} studies of {a.trials} trials ({cells * a.trials} trials) in {time.time() - started:.0f} s "
          f"with --jobs {a.jobs}", file=sys.stderr)


def run_conditions(a, out, conditions):
    """Runs `swarm eval` once per condition under `out`; one row per study."""
    rows = []
    for i, (name, extra, gust) in enumerate(conditions):
        folder = os.path.join(out, f"c{i}")
        started = time.time()
        cmd = [a.swarm, "eval", "--family", a.family, "--trials", str(a.trials), "--seed", str(a.seed),
               "--jobs", str(a.jobs), "--no-plots", "--force", "--out", folder] + extra
        print(f"[{i + 1}/{len(conditions)}] {name} ({' '.join(extra)}) ...", file=sys.stderr, flush=True)
        done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode != 0:
            sys.exit(f"eval-conditions: {' '.join(cmd)} failed:\n{done.stderr}")
        study = json.load(open(os.path.join(folder, "eval.json")))
        sweeps = json.load(open(os.path.join(folder, "sweep.json")))
        triggers = [t["trigger"] for t in study["triggers"]]
        delays = {t: delay_at(sweeps, t, FALSE_ALARMS) for t in triggers}
        rates = {t["trigger"]: t["false_alarm_rate"] for t in study["triggers"]}
        rules = json.load(open(os.path.join(folder, "rules.json")))
        rows.append((name, gust, delays, rates, time.time() - started, rules))
    return rows


def report(a, tau, rows, plot):
    """Prints the tables and the hypothesis of one set of studies and draws `plot`."""
    triggers = list(rows[0][2])
    fmt = lambda x: "-" if x is None else f"{x:.2f} s"
    print(f"## Gusts with tau {tau:g} s\n")
    print(f"Median delay at {FALSE_ALARMS:.0%} false alarms (along each sweep), {a.trials} trials, seed {a.seed}:\n")
    print("| condition | " + " | ".join(triggers) + " | study |")
    print("|---|" + "---|" * (len(triggers) + 1))
    for name, _, delays, _, secs, _ in rows:
        print(f"| {name} | " + " | ".join(fmt(delays[t]) for t in triggers) + f" | {secs:.0f} s |")
    print("\nFalse-alarm rate at the design point:\n")
    print("| condition | " + " | ".join(triggers) + " |")
    print("|---|" + "---|" * len(triggers))
    for name, _, _, rates, _, _ in rows:
        print(f"| {name} | " + " | ".join("-" if rates[t] is None else f"{rates[t]:.1%}" for t in triggers) + " |")
    families = list(rule_delays(rows[0][5]))
    print(f"\nThe rule grid: median delay at the {FALSE_ALARMS:.0%} point (chosen on the design trials, "
          "measured on the report trials):\n")
    print("| condition | " + " | ".join(families) + " |")
    print("|---|" + "---|" * len(families))
    for name, _, _, _, _, rules in rows:
        d = rule_delays(rules)
        print(f"| {name} | " + " | ".join(fmt(d.get(f)) for f in families) + " |")
    print("\nHypothesis (declared before the runs): for gusts of 0.1 m/s or more, the HDDM's delay at "
          f"{FALSE_ALARMS:.0%} false alarms is lower than the best speed rule's (the rule grid, report trials).")
    for name, gust, _, _, _, rules in rows:
        if gust is None or gust < 0.1:
            continue
        h = rules["hypothesis"]
        if h.get("holds") is None:
            verdict = "undecided: the HDDM or every speed rule lacks a 5% point, or detects nothing there"
        else:
            verdict = "holds" if h["holds"] else "does not hold"
        print(f"- {name}: hddm {fmt(h.get('hddm_delay_p50'))}, best speed rule {h.get('best_speed_rule') or '-'} "
              f"{fmt(h.get('best_speed_rule_delay_p50'))}: {verdict}")
    gust_rows = [r for r in rows if r[1] is not None]
    svg_plot(plot, f"{a.family}, {a.trials} trials, seed {a.seed}, gust tau {tau:g} s (report trials)",
             [r[1] for r in gust_rows], {f: [rule_delays(r[5]).get(f) for r in gust_rows] for f in families})
    print(f"\nplot: {plot}\n")




if __name__ == "__main__":
    main()
