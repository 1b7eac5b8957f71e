#!/usr/bin/python3
"""Draws the figures that any set of shaker run files supports (run `shaker analyze` on them
first for the fitted curves, extrema and slit fits):

    /usr/bin/python3 python/plot_run.py --out figs FILE.h5 [FILE.h5 ...]
    /usr/bin/python3 python/plot_run.py --series --out figs FILE.h5    # only T, T_z, P(t)

every run: its time series T(t), T_z(t), P_int(t) (and P_wall(t) in a slit), series_NAME;
quench runs: relaxation, h(r, t) per run, extremum scaling, collapse, Voronoi snapshots;
steady runs: rho_z and h(r), S(k) / S(k, omega) / MSD, Voronoi snapshots; slit runs grouped by
protocol: finite-size fits or the slit-quench series, scaling and t_E figures.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shaker_figures as sf  # noqa: E402
import shaker_io  # noqa: E402


def series_figure(path, stem):
    """T, T_z and the pressures of one run against t, with the ensemble's standard errors; a
    quench on a log time axis (the early relaxation is fast), a steady state on a linear one."""
    import matplotlib.pyplot as plt
    run = shaker_io.load(path)
    drv = run.scene.get("driving", {})
    quench = "quench_to" in drv
    names = [("temperature", "T", "T (m σ²/τ0²)"), ("temperature_z", "T_z", "T_z (m σ²/τ0²)"),
             ("pressure_internal", "P_int", "P_int (m/τ0²)")]
    if run.geometry == "slit":
        names.append(("pressure_wall", "P_wall", "P_wall (m/τ0²)"))
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.6), layout="constrained")
    for ax, (key, short, label) in zip(axes, names):
        s = run.series.get(key)
        if s is None or len(s.time) == 0:
            ax.text(0.5, 0.5, "no %s series in this file\n(protocol.sample_interval = 0 or "
                    "observers.time_series = false)" % short, transform=ax.transAxes, ha="center",
                    va="center", fontsize=8, color="0.4")
        else:
            ax.plot(s.time, s.value, "-", color="C0", lw=1)
            if (s.error > 0).any():
                ax.fill_between(s.time, s.value - s.error, s.value + s.error, color="C0", alpha=0.25, lw=0,
                                label="±1 s.e. over realizations")
                ax.legend(fontsize=7, loc="best")
            if quench and (s.time > 0).all():
                ax.set_xscale("log")
        ax.set_xlabel("t (τ0)" + (", log scale" if quench else ""))
        ax.set_ylabel(label)
    a_i = float(drv.get("amplitude", 0))
    title = "%s, L = %s σ, %s" % (run.geometry, " × ".join("%g" % x for x in run.box[:2]),
                                   "A_I = %g σ → A_F = %g σ at t = 0" % (a_i, float(drv["quench_to"]))
                                   if quench else "A = %g σ" % a_i)
    k = run.summary.get("realizations")
    fig.suptitle(title + ("" if k is None else ", %d realization%s" % (k, "s" if k != 1 else "")), fontsize=10)
    return sf.save(fig, stem)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--out", default="figures")
    ap.add_argument("--series", action="store_true", help="only the time series of each run")
    args = ap.parse_args()
    out = []

    def stem(name):
        return os.path.join(args.out, name)

    for p in args.files:
        out += series_figure(p, stem("series_" + os.path.splitext(os.path.basename(p))[0]))
    if args.series:
        for p in out:
            print(p)
        return
    runs = [sf.Run(p) for p in args.files]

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
