#!/usr/bin/python3
"""Markdown rows of the sound table of docs/analysis.md from `shaker analyze` JSON files (the
steady runs' "sound" entries): per box c(k_min), c_0 from the relaxation model (= c_s), c_inf,
the fit's chi2/dof and the through-origin fit; per amplitude gamma and c_0 from dP/drho.

    /usr/bin/python3 python/sound_table.py analysis_A3.json [analysis_A2.json ...]
"""
import json
import math
import sys

import h5py

NAMES = {0.002: "A1", 0.005: "A2", 0.05: "A3"}


def fmt(m, aw=None, digits=3):
    """value ± error [± systematic] [(value / aw)], to two significant digits of the error."""
    if not isinstance(m, dict) or m.get("value") is None:
        return "—"
    v, e = m["value"], m["error"] or 0.0
    d = max(0, 1 - int(math.floor(math.log10(e)))) if e > 0 else digits
    s = "%.*f ± %.*f" % (d, v, d, e)
    if m.get("systematic"):
        s += " ± %.*f" % (d, m["systematic"])
    if aw:
        da = max(0, 1 - int(math.floor(math.log10(e / aw)))) if e > 0 else digits
        s += " (%.*f)" % (da, v / aw)
    return s


def run_info(path):
    with h5py.File(path, "r") as f:
        k = int(f.attrs["realizations"]) if "realizations" in f.attrs else 1
        t = f["results/temperature/time"][()]
        return k, float(t[-1] + 0.5 * (t[1] - t[0]))


def main(paths):
    rows, summary = [], []
    for p in paths:
        with open(p) as f:
            j = json.load(f)
        best = None
        for path, entry in sorted(j["files"].items(), key=lambda x: x[1].get("Lx", 0)):
            s = entry.get("sound")
            if not s:
                continue
            aw, name = s["A_omega"], NAMES.get(s["amplitude"], "A=%g" % s["amplitude"])
            k, t = run_info(path)
            fit = s.get("model_fit") or {}
            sh = s["shells"]
            c_min = {"value": sh["c"][0], "error": sh["c_error"][0]} if sh["k"] else None
            c0 = fmt(s.get("c_0_model"), aw)
            if c0 == "—" and s.get("c_0_squared_model"):
                c0 = "not determined (c_0² = %s)" % fmt(s["c_0_squared_model"])
            rows.append("| %s | %g | %d | %g | %s (%.2f) | %s | %s | %s | %.2f | %s |" % (
                name, s["L"], k, t, fit.get("shells", "—") if fit.get("ok") else "no fit", s.get("k_fit_max") or 0,
                fmt(c_min, aw), c0,
                fmt(s.get("c_inf"), aw), fit.get("chi2_per_dof") or 0, fmt(s.get("c_origin_fit"), aw)))
            best = s
        if best:
            g, th, c0 = best.get("gamma"), best.get("c_0_thermo"), best.get("c_0_model")
            pull = "—"
            if best.get("c_s_vs_thermo_pull") is not None:
                pull = "%.1f" % best["c_s_vs_thermo_pull"]
            gf = best.get("gamma_fit") or {}
            summary.append("| %s | %s, %d (%.2f) | %.3g (%.2f) | %s | %s | %s |" % (
                NAMES.get(best["amplitude"], "?"), fmt(g), gf.get("realization_pairs", 0),
                gf.get("chi2_per_dof") or 0, gf.get("rate_late") or 0, gf.get("chi2_per_dof_late") or 0,
                fmt(th, best["A_omega"]), fmt(c0, best["A_omega"]), pull))
    print("\n".join(rows))
    print()
    print("\n".join(summary))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(__doc__)
    main(sys.argv[1:])
