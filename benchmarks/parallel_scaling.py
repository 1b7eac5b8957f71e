#!/usr/bin/python3
"""Parallel event-driven engine: events/s versus threads and the scaling model (issue 5).

Runs benchmarks/bench_parallel_edmd for the chosen boxes and regimes (variants serial, p1d1,
p1d2, p2d2: see that file), prints events/s, speed-up and parallel efficiency of two threads,
where the time goes, and the model of docs/parallel.md ("Scaling model") evaluated with the
measured parameters for 2, 16 and 64 cores.

    benchmarks/parallel_scaling.py [--bench build-par/benchmarks/bench_parallel_edmd]
                                   [--sizes 100 200 400] [--regimes A1 A3 quench_A3_A1]
                                   [--events 3e6] [--model-only]
"""
import argparse
import json
import math
import os
import subprocess
import sys

VARIANTS = ["serial", "p1d1", "p1d2", "p2d2"]


def run(bench, L, regime, variant, events):
    name = f"parallel_edmd/L:{L}/{regime}/{variant}/"
    env = dict(os.environ, SHAKER_BENCH_EVENTS=str(events))
    out = subprocess.run([bench, "--benchmark_filter=^" + name, "--benchmark_format=json"],
                         capture_output=True, text=True, env=env, check=True).stdout
    return json.loads(out)["benchmarks"][0]


# Expected maximum of P standard normal variables (the slowest strip of P).
def max_normal(P):
    table = {1: 0.0, 2: 0.5642, 4: 1.0294, 8: 1.4236, 16: 1.7660, 32: 2.0697, 64: 2.4093}
    return table.get(P, math.sqrt(2 * math.log(P)))


def model(P, L, tiles, p):
    """Speed-up on P cores of a bulk box L x L (rho = 0.5) cut into P strips or sqrt(P)^2 tiles."""
    h, q, rho = p["halo"], p["events_per_sphere"], 0.5
    N = rho * L * L
    if tiles:
        k = int(round(math.sqrt(P)))
        a = L / k
        if k * k != P or k < 2 or a < 2 * h + 2:
            return None
        f_h = ((a + 2 * h) ** 2 - a * a) / (a * a)
        boundary = P * 2 * a  # each tile's 4 sides, each shared by two tiles
    else:
        w = L / P
        if w < 2 * h + 2:
            return None
        f_h = 2 * h / w
        boundary = P * L
    E_w = q * N / P                                   # events per domain per window
    phi = p["fail_per_window_per_800"] * boundary / 800.0
    imb = p["kappa"] * max_normal(P) / math.sqrt(E_w)
    barrier = 2 * p["barrier_us"] * max(1.0, math.log2(P)) * 1e-6 / (E_w * p["event_s"])
    denom = (1 + p["o"]) * (1 + f_h) * (1 + phi) + p["r"] * f_h + imb + barrier
    return P / denom, dict(f_h=f_h, phi=phi, imb=imb, barrier=barrier)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", default="build-par/benchmarks/bench_parallel_edmd")
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 200, 400])
    ap.add_argument("--regimes", nargs="+", default=["A1", "A3", "quench_A3_A1"])
    ap.add_argument("--events", type=float, default=3e6)
    ap.add_argument("--model-only", action="store_true")
    args = ap.parse_args()
    # Model parameters; the defaults are the docs' measured values (L = 400, two strips).
    p = dict(halo=4, events_per_sphere=0.4, o=0.027, r=0.3, fail_per_window_per_800=0.0024,
             kappa=1.5, barrier_us=1.0, event_s=0.6e-6)
    if not args.model_only:
        rows = {}
        for L in args.sizes:
            for regime in args.regimes:
                for v in VARIANTS:
                    b = run(args.bench, L, regime, v, args.events)
                    rows[(L, regime, v)] = b
                s, w = rows[(L, regime, "serial")], rows[(L, regime, "p1d2")]
                two = rows[(L, regime, "p2d2")]
                speed = two["events_per_second"] / s["events_per_second"]
                busy = two["s_run_cpu"] / max(1e-9, two["s_run"])
                print(f"L={L:4d} {regime:13s} serial {s['events_per_second']:.3e}/s  "
                      f"p1d1 {rows[(L, regime, 'p1d1')]['events_per_second']:.3e}  "
                      f"p1d2 {w['events_per_second']:.3e}  p2d2 {two['events_per_second']:.3e}  "
                      f"speed-up {speed:.2f} efficiency {speed / 2:.2f}  | halo {two['halo_fraction']:.3f} "
                      f"zone {two['zone_fraction']:.3f} rerun {two['rerun_fraction']:.4f} "
                      f"failed {two['failed_windows']:.0f}/{two['windows']:.0f} rebalances {two['rebalances']:.0f} "
                      f"| thread-s run {two['s_run']:.2f} wait {two['s_wait']:.3f} check {two['s_check']:.4f} "
                      f"rerun {two['s_rerun']:.3f} refresh {two['s_sync']:.3f} rebalance {two['s_rebalance']:.3f} "
                      f"| cpu/wall in run {busy:.2f}", flush=True)
    print("\nmodel (docs/parallel.md): predicted speed-up")
    for L in (400, 800):
        for P in (2, 16, 64):
            for tiles in (False, True):
                m = model(P, L, tiles, p)
                kind = "tiles" if tiles else "strips"
                if m is None:
                    continue
                S, t = m
                print(f"  L={L} P={P:2d} {kind:6s}: {S:5.2f}x  (halo {t['f_h']:.3f}, failed {t['phi']:.3f}, "
                      f"imbalance {t['imb']:.3f}, barriers {t['barrier']:.4f})")


if __name__ == "__main__":
    main()
