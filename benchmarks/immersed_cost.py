#!/usr/bin/python3
"""What immersed bodies cost (docs/immersed.md): events/s of the event-driven engine on a fixed
workload, alternating runs of two shaker binaries (a build without bodies support as the
baseline, and this one) on scenes *without* bodies, and this build on the same box *with* two
plates and two cylinders. The ratio is taken pair by pair (A B A B ...), so that the machine's
drifting speed cancels; the median and range of the pairs are printed.

    benchmarks/immersed_cost.py --shaker build/drivers/shaker --baseline OLD/build/drivers/shaker \\
        [--repeat 7] [--time-a3 30] [--time-a1 600]

Workload: bulk L = 100 (N = 5000), from the lattice start (no equilibration), production of
--time-a3 tau0 at A3 and --time-a1 tau0 at A1 (about 1.5 s each), time series only.
"""
import argparse
import json
import os
import statistics
import subprocess
import tempfile

BODIES = ["bodies.plate_x=[25, 75]", "bodies.cylinder_x=[50, 50]",
          "bodies.cylinder_y=[30, 70]", "bodies.cylinder_radius=5"]


def rate(shaker, amplitude, t, extra):
    with tempfile.TemporaryDirectory() as d:
        scene = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scenes", "bulk_A3.toml")
        cmd = [shaker, "run", scene, "--set", "geometry.L=100", "--set", f"driving.amplitude={amplitude}",
               "--set", "protocol.equilibrate=0", "--set", f"protocol.time={t}",
               "--set", f'run.output="{d}/b.h5"', "--json", "--quiet", "--threads", "1", "--core-check", "off"]
        for s in extra:
            cmd += ["--set", s]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out)["events_per_second"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shaker", default="build/drivers/shaker")
    ap.add_argument("--baseline", required=True, help="a shaker built before immersed bodies")
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--time-a3", type=float, default=30.0)
    ap.add_argument("--time-a1", type=float, default=600.0)
    a = ap.parse_args()
    for name, amp, t in (("A3", 0.05, a.time_a3), ("A1", 0.002, a.time_a1)):
        base, new, body = [], [], []
        for _ in range(a.repeat):
            base.append(rate(a.baseline, amp, t, []))
            new.append(rate(a.shaker, amp, t, []))
            body.append(rate(a.shaker, amp, t, BODIES))
        r = [n / b for n, b in zip(new, base)]
        rb = [x / n for x, n in zip(body, new)]
        print(f"{name}: without bodies, this build / baseline: median {statistics.median(r):.3f} "
              f"(range {min(r):.3f}-{max(r):.3f}); events/s {statistics.median(new):.3g} vs "
              f"{statistics.median(base):.3g}")
        print(f"{name}: with 2 plates + 2 cylinders / without, this build: median "
              f"{statistics.median(rb):.3f} (range {min(rb):.3f}-{max(rb):.3f})")


if __name__ == "__main__":
    main()
