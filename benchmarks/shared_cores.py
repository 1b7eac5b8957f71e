#!/usr/bin/python3
"""A single system with --threads 2 on a machine whose cores other work shares (issue: "a
parallel engine that never collapses on a busy node"). A fixed workload per case: bulk
L = 100 (N = 5 000) and L = 400 (N = 80 000) at A3 = 0.05, equilibrated briefly, then a
production window of about --events counted events (pair + plate + wall); events/s from
`shaker --json` (production only).

For each box and each number of competing CPU-bound processes (--competitors, default 0 and
1; each is `python3 -c 'while True: pass'`, started before and killed after every round),
a round runs, alternating, in the same conditions:

    serial   --threads 1
    auto     --threads 2                      (the driver's choice: --core-check load)
    engine   --threads 2 --core-check off     (the parallel engine whatever the load)

and prints each one's events/s and its ratio to the serial run of the same round; with
--repeat R the median ratio over R rounds, with the range. The load average before and after
is printed: on this shared 2-core machine other tenants change the figures by tens of percent.

    benchmarks/shared_cores.py [--shaker build/drivers/shaker] [--sizes 100 400]
                               [--competitors 0 1] [--repeat 3] [--events 6e6]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

# Counted events per sphere per tau0 at A3 in steady state (pair + plate): about 15.
EVENTS_PER_SPHERE_TIME = 15.0
EQUILIBRATE = 3.0  # tau0: enough for the engine's rate (the temperature needs ~20, not the speed)


def run(shaker, L, threads, core_check, events, seed):
    n = 0.5 * L * L
    t = max(1.0, events / (EVENTS_PER_SPHERE_TIME * n))
    with tempfile.TemporaryDirectory() as d:
        cmd = [shaker, "bulk", "--L", str(L), "--amplitude", "0.05", "--equilibrate",
               str(EQUILIBRATE), "--time", f"{t:.3g}", "--sample-interval", f"{t:.3g}",
               "--threads", str(threads), "--core-check", core_check, "--seed", str(seed),
               "--json", "--quiet", "--out", f"{d}/bench.h5"]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def loadavg():
    with open("/proc/loadavg") as f:
        return f.read().split()[0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shaker", default="build/drivers/shaker")
    ap.add_argument("--sizes", type=float, nargs="+", default=[100, 400])
    ap.add_argument("--competitors", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--events", type=float, default=6e6)
    a = ap.parse_args()
    variants = [("serial", 1, "load"), ("auto", 2, "load"), ("engine", 2, "off")]
    print(f"# shared_cores.py --events {a.events:g} --repeat {a.repeat}; load before {loadavg()}")
    for L in a.sizes:
        for c in a.competitors:
            ratios = {v[0]: [] for v in variants[1:]}
            rates = {v[0]: [] for v in variants}
            notes = {}
            for r in range(a.repeat):
                hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(c)]
                try:
                    time.sleep(0.5 if c else 0.0)
                    got = {}
                    for name, threads, check in variants:
                        j = run(a.shaker, L, threads, check, a.events, 1 + r)
                        got[name] = j["events_per_second"]
                        rates[name].append(got[name])
                        notes[name] = (j["parallelism"], j.get("parallel_efficiency"),
                                       j.get("seconds_engine"), j.get("seconds_one_thread"),
                                       j.get("barrier_sleeps"))
                finally:
                    for h in hogs:
                        h.kill()
                        h.wait()
                for name in ratios:
                    ratios[name].append(got[name] / got["serial"])
                print(f"L = {L:g}, {c} competing: " + ", ".join(
                    f"{k} {v:.3g}/s" for k, v in got.items()) + f"  (load {loadavg()})", flush=True)
            for name, rs in ratios.items():
                mode, eff, eng, solo, sleeps = notes[name]
                extra = f", engine efficiency {eff:.2f}" if eff is not None else ""
                if solo is not None and eng:
                    extra += f", one thread {solo:.1f} of {eng:.1f} s"
                print(f"  L = {L:g}, {c} competing, {name}: {statistics.median(rs):.2f}x serial "
                      f"(range {min(rs):.2f}-{max(rs):.2f}; serial median "
                      f"{statistics.median(rates['serial']):.3g}/s; last run: {mode}{extra})",
                      flush=True)
    print(f"# load after {loadavg()}")


if __name__ == "__main__":
    main()
