#!/usr/bin/python3
"""Draws the figures that any set of shaker run files supports (run `shaker analyze` on them
first for the fitted curves, extrema and slit fits):

    /usr/bin/python3 python/plot_run.py --out figs FILE.h5 [FILE.h5 ...]

quench runs: relaxation, h(r, t) per run, extremum scaling, collapse, Voronoi snapshots;
steady runs: rho_z and h(r), S(k) / S(k, omega) / MSD, Voronoi snapshots; slit runs grouped by
protocol: finite-size fits or the slit-quench series, scaling and t_E figures.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shaker_figures as sf  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--out", default="figures")
    args = ap.parse_args()
    runs = [sf.Run(p) for p in args.files]
    out = []

    def stem(name):
        return os.path.join(args.out, name)

    def name(r):
        return "%s_%s_Lx%g" % (r.geometry, r.label.replace("→", "_to_"), r.lx)

    bulk_q = [r for r in runs if r.quench and r.geometry == "bulk"]
    bulk_s = [r for r in runs if not r.quench and r.geometry == "bulk"]
    slit_s = [r for r in runs if not r.quench and r.geometry == "slit"]
    slit_q = [r for r in runs if r.quench and r.geometry == "slit"]
    if bulk_q:
        out += sf.relaxation(bulk_q, stem("relaxation"))
        out += sf.extremum_scaling(bulk_q, stem("extremum_scaling"))
        out += sf.collapse(bulk_q, stem("collapse"))
        for r in bulk_q:
            out += sf.correlation_series(r, stem("correlation_" + name(r)))
    if bulk_s:
        out += sf.steady_profiles(bulk_s, stem("steady_rho_z_and_h"))
        out += sf.steady_dynamics(bulk_s, stem("steady_structure_msd"))
    if slit_s:
        out += sf.slit_steady(slit_s, bulk_s, stem("slit_steady_vs_inverse_Lx"))
    if slit_q:
        groups = {}
        for r in slit_q:
            groups.setdefault((r.a_i, r.a_f), []).append(r)
        results = []
        for key, g in sorted(groups.items()):
            out += sf.slit_quench_series(g, stem("slit_quench_" + name(g[0])))
            results.append((g[0].label, g[0].analysis.get("slit_quench", {})))
        out += sf.slit_quench_scaling(results, stem("slit_quench_scaling"))
        out += sf.slit_quench_te(results, stem("slit_quench_tE"))
    for r in runs:
        if r.snapshots:
            out += sf.snapshots(r, stem("snapshots_" + name(r)))
    for p in out:
        print(p)


if __name__ == "__main__":
    main()
