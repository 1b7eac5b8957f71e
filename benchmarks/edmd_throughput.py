#!/usr/bin/python3
"""Event-driven engine throughput: events/s by kind and peak memory for the bulk steady
states (issue: engine, "Benchmarks"). A fixed workload per case: equilibrate, then a
production window; figures are those of the production window, from `shaker --json`.

    benchmarks/edmd_throughput.py [--shaker build/drivers/shaker] [--sizes 100 400]
"""
import argparse
import json
import subprocess
import sys
import tempfile

AMPLITUDES = {"A1": 0.002, "A2": 0.005, "A3": 0.05}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shaker", default="build/drivers/shaker")
    ap.add_argument("--sizes", type=float, nargs="+", default=[100.0, 400.0])
    ap.add_argument("--amplitudes", nargs="+", default=list(AMPLITUDES))
    ap.add_argument("--equilibrate", type=float, default=20.0)
    ap.add_argument("--time", type=float, default=None, help="production time (default: 2e6 events' worth)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = []
    for L in args.sizes:
        for name in args.amplitudes:
            t = args.time if args.time else (20.0 if L <= 100 else 2.0)
            with tempfile.TemporaryDirectory() as d:
                cmd = [args.shaker, "bulk", "--L", str(L), "--amplitude", str(AMPLITUDES[name]),
                       "--equilibrate", str(args.equilibrate), "--time", str(t), "--quiet", "--json",
                       "--threads", str(args.threads), "--out", f"{d}/bench.h5", "--sample-interval", str(t)]
                out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            j = json.loads(out)
            w = j["wall_seconds"]
            rows.append({"L": L, "amplitude": name, "N": j["N"], "events_per_second": j["events_per_second"],
                         "pair_per_s": j["events"]["pair"] / w, "plate_per_s": j["events"]["plate"] / w,
                         "cell_per_s": j["events"]["cell"] / w,
                         "bytes_per_sphere": j["peak_memory_bytes"] / j["N"], "wall_seconds": w,
                         "collision_rate": j["collision_rate"], "temperature": j["temperature"]["mean"]})
            r = rows[-1]
            if not args.json:
                print(f"L={L:5.0f} {name} N={r['N']:6d}  {r['events_per_second']:.3e} events/s "
                      f"(pair {r['pair_per_s']:.2e}, plate {r['plate_per_s']:.2e}; cell crossings "
                      f"{r['cell_per_s']:.2e}/s not counted)  {r['bytes_per_sphere']:.0f} B/sphere peak RSS  "
                      f"T={r['temperature']:.4g} r_c={r['collision_rate']:.3g}", flush=True)
    if args.json:
        json.dump(rows, sys.stdout, indent=2)


if __name__ == "__main__":
    main()
