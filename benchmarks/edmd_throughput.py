#!/usr/bin/python3
"""Event-driven engine throughput: events/s by kind and peak memory for the bulk steady states
(issue: engine, "Benchmarks"). A fixed workload per case: equilibrate, then a production
window of about --events counted events (pair + plate); figures are those of the production
window, from `shaker --json`.

The window is sized by events, not by time: the event rate per tau0 differs by more than ten
between A1 and A3 (about 34 events per sphere per tau0 at A3, 2-3 at A1), so a fixed time
would measure A1 over a tenth of a second. A short probe run (same equilibration, production
--probe tau0) gives the case's rate; the measured run then lasts events / rate. Each case is
equilibrated into its steady state first (EQUILIBRATION below).

    benchmarks/edmd_throughput.py [--shaker build/drivers/shaker] [--sizes 100 400] [--repeat 3]

With --repeat R each case is measured R times, in rounds over all cases, and the median run
is reported with the range: on a shared machine one run can be off by more than a factor 1.5.
"""
import argparse
import json
import subprocess
import sys
import tempfile

AMPLITUDES = {"A1": 0.002, "A2": 0.005, "A3": 0.05}
# Equilibration (tau0) that reaches each steady state at L = 100: the temperature of a 100 tau0
# window no longer drifts beyond its standard error when the equilibration is doubled
# (A1: T = 0.078-0.079 from 100 tau0 on, 0.2 after 10; A2: 0.52 from 100 on, 0.55 after 10;
# A3: 58 +- 0.5 from 10 on). The slow cases are the cheap ones: A1 has ~3 events per sphere
# per tau0, A3 ~35.
EQUILIBRATION = {"A1": 100.0, "A2": 100.0, "A3": 20.0}


def run_case(shaker, L, amplitude, equilibrate, t, threads, seed):
    with tempfile.TemporaryDirectory() as d:
        cmd = [shaker, "bulk", "--L", str(L), "--amplitude", str(amplitude),
               "--equilibrate", str(equilibrate), "--time", str(t), "--quiet", "--json",
               "--threads", str(threads), "--seed", str(seed), "--out", f"{d}/bench.h5",
               "--sample-interval", str(t)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shaker", default="build/drivers/shaker")
    ap.add_argument("--sizes", type=float, nargs="+", default=[100.0, 400.0])
    ap.add_argument("--amplitudes", nargs="+", default=list(AMPLITUDES), choices=list(AMPLITUDES))
    ap.add_argument("--equilibrate", type=float, default=None,
                    help="equilibration time (tau0; default per amplitude: %s)" % EQUILIBRATION)
    ap.add_argument("--events", type=float, default=4e6,
                    help="counted events (pair + plate) in the production window (default 4e6)")
    ap.add_argument("--probe", type=float, default=0.5, help="production time of the probe run (tau0)")
    ap.add_argument("--time", type=float, default=None, help="fixed production time instead of --events")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1,
                    help="measured runs per case, taken in rounds over the cases; the median is reported")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.events <= 0 or args.probe <= 0:
        ap.error("--events and --probe must be > 0")
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    cases = []
    for L in args.sizes:
        for name in args.amplitudes:
            eq = args.equilibrate if args.equilibrate is not None else EQUILIBRATION[name]
            t = args.time
            if t is None:
                probe = run_case(args.shaker, L, AMPLITUDES[name], eq, args.probe, args.threads, args.seed)
                counted = probe["events"]["pair"] + probe["events"]["plate"]
                t = args.events * probe["simulated_time"] / max(counted, 1)
            cases.append((L, name, eq, t))
    # Repeats go round the cases (every case once, then again): the host's speed drifts over
    # minutes, and a case measured three times in a row would see one moment of it.
    runs = {c: [] for c in cases}
    for _ in range(args.repeat):
        for c in cases:
            L, name, eq, t = c
            runs[c].append(run_case(args.shaker, L, AMPLITUDES[name], eq, t, args.threads, args.seed))
    rows = []
    for c in cases:
        L, name, eq, t = c
        by_rate = sorted(runs[c], key=lambda j: j["events_per_second"])
        j = by_rate[len(by_rate) // 2]  # the median run (the upper one of an even count)
        w = j["wall_seconds"]
        rows.append({"L": L, "amplitude": name, "N": j["N"], "production_time": t,
                     "events_per_second": j["events_per_second"],
                     "events_per_second_runs": [r["events_per_second"] for r in runs[c]],
                     "counted_events": j["events"]["pair"] + j["events"]["plate"],
                     "pair_per_s": j["events"]["pair"] / w, "plate_per_s": j["events"]["plate"] / w,
                     "cell_per_s": j["events"]["cell"] / w,
                     "bytes_per_sphere": max(r["peak_memory_bytes"] for r in runs[c]) / j["N"],
                     "wall_seconds": w,
                     "collision_rate": j["collision_rate"], "temperature": j["temperature"]["mean"]})
        r = rows[-1]
        if not args.json:
            spread = ""
            if args.repeat > 1:
                lo, hi = by_rate[0]["events_per_second"], by_rate[-1]["events_per_second"]
                spread = f" (median of {args.repeat}: {lo:.2e}-{hi:.2e})"
            print(f"L={L:5.0f} {name} N={r['N']:6d}  {r['events_per_second']:.3e} events/s{spread} "
                  f"(pair {r['pair_per_s']:.2e}, plate {r['plate_per_s']:.2e}; cell crossings "
                  f"{r['cell_per_s']:.2e}/s not counted)  {r['bytes_per_sphere']:.0f} B/sphere peak RSS  "
                  f"[{r['counted_events']:.2e} events in {r['production_time']:.3g} tau0, {w:.2f} s]  "
                  f"T={r['temperature']:.4g} r_c={r['collision_rate']:.3g}", flush=True)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)


if __name__ == "__main__":
    main()
