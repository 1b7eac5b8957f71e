#!/usr/bin/python3
"""Parallel event-driven engine: events/s and memory versus threads, and the scaling model
(issues 5, 21).

Runs benchmarks/bench_parallel_edmd for the chosen boxes, regimes and variants (serial, p1d1,
p1d2, p2d2, p1t4, p2t4, pNauto: see that file), one case per process, and prints events/s, the
speed-up over serial, memory per sphere (peak RSS / N), where the time goes, and the model of
docs/parallel.md ("Scaling model") for strips and tiles on 2, 16 and 64 cores.

    benchmarks/parallel_scaling.py [--bench build/benchmarks/bench_parallel_edmd]
                                   [--sizes 100 200 400 800 1600] [--regimes A1 A3 quench_A3_A1]
                                   [--variants serial p2d2 p2t4 p16auto ...] [--events 3e6]
                                   [--time-limit 60] [--equilibrate 1] [--repeat 5] [--model-only]

On a machine with 16 cores, one command with a fixed event count and a time limit per case:

    benchmarks/parallel_scaling.py --sizes 400 1600 --regimes A3 \
        --variants serial p2d2 p4auto p8auto p16auto --events 2e7 --time-limit 120 --equilibrate 0.3
"""
import argparse
import json
import math
import os
import statistics
import subprocess
import sys

VARIANTS = ["serial", "p1d1", "p1d2", "p2d2", "p1t4", "p2t4"]


def run(bench, L, regime, variant, events, time_limit=None, equilibrate=None):
    name = f"parallel_edmd/L:{L}/{regime}/{variant}/"
    env = dict(os.environ, SHAKER_BENCH_EVENTS=str(events))
    if time_limit:
        env["SHAKER_BENCH_TIME_LIMIT"] = str(time_limit)
    if equilibrate is not None:
        env["SHAKER_BENCH_EQUILIBRATE"] = str(equilibrate)
    out = subprocess.run([bench, "--benchmark_filter=^" + name, "--benchmark_format=json"],
                         capture_output=True, text=True, env=env, check=True).stdout
    return json.loads(out)["benchmarks"][0]


# Expected maximum of P standard normal variables (the slowest strip of P).
def max_normal(P):
    table = {1: 0.0, 2: 0.5642, 4: 1.0294, 8: 1.4236, 16: 1.7660, 32: 2.0697, 64: 2.4093}
    return table.get(P, math.sqrt(2 * math.log(P)))


def model(P, L, grid, p):
    """Speed-up on P cores of a bulk box L x L (rho = 0.5) cut into grid = (A, B) tiles, A B = P
    (strips: B = 1). None where a tile is narrower than 2 halo + 2 cells along a split axis."""
    A, B = grid
    h, q, rho = p["halo"], p["events_per_sphere"], 0.5
    N = rho * L * L
    w, v = L / A, L / B
    if (A > 1 and w < 2 * h + 2) or (B > 1 and v < 2 * h + 2):
        return None
    hx, hy = (2 * h if A > 1 else 0), (2 * h if B > 1 else 0)
    # The halo frame, corners included, relative to the tile; p["halo_calibration"] is the
    # measured halo work over this geometric count (2 x 2 tiles and strips, L = 400).
    f_h = p["halo_calibration"] * ((w + hx) * (v + hy) - w * v) / (w * v)
    boundary = (A * L if A > 1 else 0) + (B * L if B > 1 else 0)
    E_w = q * N / P                                   # events per domain per window
    phi = p["fail_per_window_per_800"] * boundary / 800.0
    imb = p["kappa"] * max_normal(P) / math.sqrt(E_w)
    barrier = 2 * p["barrier_us"] * max(1.0, math.log2(P)) * 1e-6 / (E_w * p["event_s"])
    r = p["r_tiles"] if A > 1 and B > 1 else p["r"]
    denom = (1 + p["o"]) * (1 + f_h) * (1 + phi) + r * f_h + imb + barrier
    return P / denom, dict(f_h=f_h, phi=phi, imb=imb, barrier=barrier)


def grids(P):
    return [(a, P // a) for a in range(P, 0, -1) if P % a == 0]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_bench = "build/benchmarks/bench_parallel_edmd"
    if not os.path.exists(default_bench) and os.path.exists("build-par/benchmarks/bench_parallel_edmd"):
        default_bench = "build-par/benchmarks/bench_parallel_edmd"
    ap.add_argument("--bench", default=default_bench)
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 400])
    ap.add_argument("--regimes", nargs="+", default=["A1", "A3", "quench_A3_A1"])
    ap.add_argument("--variants", nargs="+", default=VARIANTS)
    ap.add_argument("--events", type=float, default=3e6, help="production events per case")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds of production per case, at most")
    ap.add_argument("--equilibrate", type=float, default=None, help="untimed tau0 before (default 3 A1, 1 A3)")
    ap.add_argument("--repeat", type=int, default=1,
                    help="rounds over the variants; with serial among them, the median and range of each speed-up")
    ap.add_argument("--model-only", action="store_true")
    args = ap.parse_args()
    # Model parameters; the defaults are the docs' measured values (L = 400, strips and 2 x 2,
    # 4 x 4, 8 x 8 tiles, docs/parallel.md "Scaling model"): r is the refresh and check per
    # halo event for strips, r_tiles for tiles, the band lists and owned copies written at the
    # end of each window included (one thread: 0.56 for strips; 0.72 for 2 x 2, 0.69 for
    # 4 x 4 and 0.60 for 8 x 8 tiles, the 4 x 4 value taken).
    p = dict(halo=4, events_per_sphere=0.4, o=0.027, r=0.56, r_tiles=0.69, fail_per_window_per_800=0.0024,
             kappa=1.5, barrier_us=1.0, event_s=0.6e-6, halo_calibration=1.0)
    if not args.model_only:
        for L in args.sizes:
            for regime in args.regimes:
                # Rounds over the variants (A B A B ...), so that a drift of the machine's speed
                # hits every variant alike; each speed-up is against the serial run of its round.
                rounds = []
                for _ in range(args.repeat):
                    rows = {}
                    for v in args.variants:
                        rows[v] = run(args.bench, L, regime, v, args.events, args.time_limit, args.equilibrate)
                    rounds.append(rows)
                if args.repeat > 1 and "serial" in args.variants:
                    for v in args.variants:
                        if v == "serial":
                            continue
                        ups = sorted(r[v]["events_per_second"] / r["serial"]["events_per_second"] for r in rounds)
                        print(f"L={L:4d} {regime:13s} {v:8s} speed-up over {args.repeat} rounds: median "
                              f"{statistics.median(ups):.2f}, range {ups[0]:.2f}-{ups[-1]:.2f}", flush=True)
                rows = rounds[-1]
                base = rows.get("serial")
                for v, b in rows.items():
                    line = (f"L={L:4d} {regime:13s} {v:8s} threads {b['threads']:.0f} domains {b['domains']:.0f}"
                            f" {b['events_per_second']:.3e} events/s over {b['events']:.3g} in {b['wall_s']:.2f} s"
                            f"  memory {b['memory_per_sphere_bytes']:.0f} B/sphere")
                    if base is not None and v != "serial":
                        line += f"  speed-up {b['events_per_second'] / base['events_per_second']:.2f}"
                    if "halo_fraction" in b:
                        busy = b["s_run_cpu"] / max(1e-9, b["s_run"])
                        line += (f"  | grid {b['tiles_x']:.0f}x{b['tiles_y']:.0f} halo {b['halo_fraction']:.3f}"
                                 f" zone {b['zone_fraction']:.3f} rerun {b['rerun_fraction']:.4f}"
                                 f" failed {b['failed_windows']:.0f}/{b['windows']:.0f}"
                                 f" rebalances {b['rebalances']:.0f} | thread-s run {b['s_run']:.2f}"
                                 f" wait {b['s_wait']:.3f} check {b['s_check']:.4f} rerun {b['s_rerun']:.3f}"
                                 f" refresh {b['s_sync']:.3f} | cpu/wall in run {busy:.2f}")
                    print(line, flush=True)
    print("\nmodel (docs/parallel.md): predicted speed-up, strips and the best tile grid")
    for L in (400, 800, 1600):
        for P in (2, 16, 64):
            strips = model(P, L, (P, 1), p)
            tiled = [(model(P, L, g, p), g) for g in grids(P) if g[0] > 1 and g[1] > 1]
            tiled = [(m, g) for m, g in tiled if m is not None]
            out = f"  L={L:4d} P={P:2d}  strips: " + (f"{strips[0]:5.2f}x" if strips else "  -   ")
            if tiled:
                (S, t), g = max(tiled, key=lambda x: x[0][0])
                out += (f"   tiles {g[0]}x{g[1]}: {S:5.2f}x  (halo {t['f_h']:.3f}, failed {t['phi']:.3f}, "
                        f"imbalance {t['imb']:.3f}, barriers {t['barrier']:.4f})")
            print(out)


if __name__ == "__main__":
    main()
