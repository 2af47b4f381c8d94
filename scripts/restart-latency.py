#!/usr/bin/env python3
"""How soon a restarted agent publishes again: runs the paper scenario with
a long horizon under `swarm up --restart on-failure`, SIGKILLs agent 2 every
SPACING seconds (beyond the 10 s stable period, so every back-off is the
first, 0.5 s), and times each kill to the moment its checkpoint's sent count
moves again (polled every 2 ms). Prints each figure and the distribution.

    python3 scripts/restart-latency.py --swarm target/release/swarm [--kills 20] [--spacing 11]
"""
import argparse, os, signal, struct, subprocess, sys, tempfile, time, re

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--swarm", required=True, help="the swarm binary")
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--spacing", type=float, default=11.0, help="seconds between kills (> 10)")
    a = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    tmp = tempfile.mkdtemp(prefix="restart-latency-")
    horizon = a.kills * a.spacing + 20
    text = open(os.path.join(root, "deploy/scenarios/paper.toml")).read()
    scen = os.path.join(tmp, "paper-long.toml")
    open(scen, "w").write(text.replace("horizon = 30.0", f"horizon = {horizon}"))
    out = os.path.join(tmp, "run")
    domain = f"rl{os.getpid()}"
    # Recorded: a station under a restart policy resumes from the recording,
    # so `swarm up` refuses --no-record with --restart on-failure.
    up = subprocess.Popen([a.swarm, "up", scen, "--out", out, "--domain", domain, "--no-plots",
                           "--restart", "on-failure", "--max-restarts", str(a.kills + 1),
                           "--restart-window", "1"], stderr=subprocess.PIPE, text=True)
    checkpoint = os.path.join(out + ".partial", "logs", "agent-2.checkpoint")
    lock = os.path.join(tempfile.gettempdir(), "swarm-hddm", f"{domain}.lock")
    def sent():
        try:
            # Two slots of 56 bytes, each starting with the sent count.
            data = open(checkpoint, "rb").read()
            return max(struct.unpack_from("<Q", data, at)[0] for at in (0, 56))
        except (OSError, struct.error):
            return 0
    def agent2_pid():
        for line in open(lock).read().splitlines():
            if line.startswith("agent:2 "):
                last = int(line.split()[1])
        return last
    try:
        deadline = time.time() + 30
        while sent() == 0:
            if up.poll() is not None:
                sys.exit(f"swarm up ended before agent 2 published:\n{up.stderr.read()}")
            if time.time() > deadline: sys.exit("agent 2 never published")
            time.sleep(0.01)
        figures = []
        for i in range(a.kills):
            time.sleep(a.spacing)
            pid, before = agent2_pid(), sent()
            os.kill(pid, signal.SIGKILL)
            killed = time.monotonic()
            while sent() <= before:
                if time.monotonic() - killed > 20: sys.exit(f"kill {i + 1}: no publish within 20 s")
                time.sleep(0.002)
            figures.append(time.monotonic() - killed)
            print(f"kill {i + 1}: publishing again after {figures[-1] * 1000:.0f} ms", flush=True)
        up.send_signal(signal.SIGINT)
        up.wait(timeout=60)
    finally:
        if up.poll() is None:
            up.kill()
    f = sorted(figures)
    pct = lambda p: f[min(len(f) - 1, int(round(p / 100 * (len(f) - 1))))]
    print(f"{len(f)} kills: min {f[0]*1000:.0f} ms, p50 {pct(50)*1000:.0f} ms, "
          f"p90 {pct(90)*1000:.0f} ms, max {f[-1]*1000:.0f} ms; within 1 s: {sum(x <= 1 for x in f)} of {len(f)}")

if __name__ == "__main__":
    main()
