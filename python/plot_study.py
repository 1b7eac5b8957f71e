#!/usr/bin/python3
"""Draws every figure of one study directory written by `shaker study` (study.json, runs/*.h5
with /analysis) into DIR/figures as PNG and PDF.

    /usr/bin/python3 python/plot_study.py DIR
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shaker_figures as sf  # noqa: E402


def main(directory):
    with open(os.path.join(directory, "study.json")) as f:
        study = json.load(f)
    if study["study"] in ("immersed-steady", "immersed-quench", "inclusions"):
        import immersed_figures  # noqa: E402  (figures from analysis.json alone)
        for path in immersed_figures.draw(directory, study["study"]):
            print(path)
        return
    fig_dir = os.path.join(directory, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    main_runs = [sf.Run(r["path"]) for r in study["runs"] if r["role"] == "main"]
    purposes = [r.get("purpose", "") for r in study["runs"] if r["role"] == "main"]
    refs = [sf.Run(r["path"]) for r in study["runs"] if r["role"] == "reference"]
    kind = study["study"]
    out = []

    def stem(name):
        return os.path.join(fig_dir, name)

    def name(r):
        return r.label.replace("→", "_to_")

    if kind == "bulk-steady":
        out += sf.steady_profiles(main_runs, stem("steady_rho_z_and_h"))
        out += sf.steady_dynamics(main_runs, stem("steady_structure_msd"))
        out += sf.sound_dispersion(main_runs, stem("sound_dispersion"))
        for r in main_runs:
            out += sf.snapshots(r, stem("snapshot_" + name(r)))
    elif kind == "bulk-quench":
        # Fronts runs carry h(r, t); relaxation runs T(t), P_int(t) and the snapshots.
        fronts = [r for r, p in zip(main_runs, purposes) if p != "relaxation"]
        relax = [r for r, p in zip(main_runs, purposes) if p == "relaxation"] or fronts
        out += sf.relaxation(relax, stem("relaxation"))
        # A box-size suffix only where one quench ran in several boxes (the paper budget).
        per_quench = {}
        for r in fronts:
            per_quench.setdefault((r.a_i, r.a_f), set()).add(r.lx)
        for r in fronts:
            several = len(per_quench[(r.a_i, r.a_f)]) > 1
            out += sf.correlation_series(r, stem("correlation_" + name(r) + ("_L%g" % r.lx if several else "")))
        for r in relax:
            if (sf.amp_label(r.a_i), sf.amp_label(r.a_f)) in (("A1", "A3"), ("A3", "A1")):
                out += sf.snapshots(r, stem("snapshots_" + name(r)))
        # One entry per quench: the largest box (which holds the combined record, if any).
        largest = {}
        for r in fronts:
            key = (r.a_i, r.a_f)
            if key not in largest or r.lx > largest[key].lx:
                largest[key] = r
        front_runs = [largest[k] for k in sorted(largest)]
        out += sf.extremum_scaling(front_runs, stem("extremum_scaling"))
        out += sf.collapse(front_runs, stem("collapse"))
        if refs:
            out += sf.steady_profiles(refs, stem("reference_steady_rho_z_and_h"))
    elif kind == "slit-steady":
        out += sf.slit_steady(main_runs, refs, stem("slit_steady_vs_inverse_Lx"))
        out += sf.slit_stress_profiles(main_runs, stem("slit_stress_profile"))
        profiles = [r for r in main_runs if r.rho_z is not None]
        if profiles:
            widest = max(r.lx for r in profiles)
            out += sf.steady_profiles([r for r in profiles if r.lx == widest], stem("slit_steady_rho_z"))
            out += sf.snapshots(max(profiles, key=lambda r: (r.lx, r.a_i)), stem("slit_snapshot"))
    elif kind == "slit-quench":
        groups = {}
        for r in main_runs:
            groups.setdefault((r.a_i, r.a_f), []).append(r)
        results = []
        for key, runs in sorted(groups.items()):
            label = runs[0].label
            out += sf.slit_quench_series(runs, stem("slit_quench_" + name(runs[0])))
            results.append((label, runs[0].analysis.get("slit_quench", {})))
        out += sf.slit_quench_scaling(results, stem("slit_quench_scaling"))
        out += sf.slit_quench_te(results, stem("slit_quench_tE"))
    else:
        raise SystemExit("unknown study kind %r" % kind)
    for path in out:
        print(path)


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) == 2 else 2)
    main(sys.argv[1])
