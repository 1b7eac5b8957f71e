#!/usr/bin/python3
"""Markdown tables of a bulk-quench study's fronts and relaxations, from DIR/headline.json
(written by `shaker study bulk-quench ... --out DIR`).

    /usr/bin/python3 python/fronts_table.py DIR
"""
import json
import os
import sys

LABELS = {0.002: "A1", 0.005: "A2", 0.05: "A3"}


def measured(x, digits=3):
    """'v ± e' of a {value, error} entry, or 'none' when nothing was measured."""
    if not isinstance(x, dict) or x.get("value") is None or x.get("error") is None:
        return "none"
    return "%.*g ± %.2g" % (digits, x["value"], x["error"])


def label(a):
    return LABELS.get(round(a, 6), "A=%g" % a)


def main(directory):
    with open(os.path.join(directory, "headline.json")) as f:
        h = json.load(f)
    with open(os.path.join(directory, "study.json")) as f:
        runs = {r["name"]: r for r in json.load(f)["runs"]}
    print("| quench | type | box L | K | front | extrema (of times) | v_E (σ/τ0) | v_E / A_F ω |")
    print("|---|---|---|---|---|---|---|---|")
    for p in h["protocols"]:
        run = runs.get(p.get("fronts_run", ""), {})
        print("| %s→%s | %s | %s | %s | %s | %s / %s | %s | %s |" % (
            label(p["A_I"]), label(p["A_F"]), p["type"], run.get("Lx", "?"), p.get("realizations", "?"),
            p.get("front") or "none", p.get("extrema_found", 0), p.get("times_searched", "?"),
            measured(p.get("v_E")), measured(p.get("v_E_over_AF_omega"))))
    print()
    print("| quench | regime | points | t (τ0) | v_E (σ/τ0) | α | β | s implied | s sampled |")
    print("|---|---|---|---|---|---|---|---|---|")
    for p in h["protocols"]:
        for g in p.get("regimes", []):
            m = g.get("mechanism") or {}
            print("| %s→%s | %s | %d | %.3g–%.3g | %s | %s | %s | %s | %s |" % (
                label(p["A_I"]), label(p["A_F"]), g["name"], g["points"], g["t_min"], g["t_max"],
                measured(g.get("v_E")), measured(g.get("alpha")), measured(g.get("beta")),
                measured(m.get("s_implied")), measured(m.get("s_sampled"))))
    print()
    print("| quench | T: 1/e time of the data (τ0) | law (fitted from t) | t_rel (τ0) | t_rel A_F ω | "
          "error scale √(χ²/ν) | P_int: law | t_rel (τ0) |")
    print("|---|---|---|---|---|---|---|---|")
    for p in h["protocols"]:
        t = p.get("relaxation", {}).get("temperature", {})
        q = p.get("relaxation", {}).get("pressure_internal", {})
        scale = t.get("error_scale")
        data = t.get("time_from_data")
        print("| %s→%s | %s | %s (%s) | %s | %s | %s | %s | %s |" % (
            label(p["A_I"]), label(p["A_F"]), "%.3g" % data if data else "none",
            t.get("model") or "none", "%.3g" % (t.get("fit_from") or 0), measured(t.get("time")),
            measured(t.get("time_times_AF_omega")), "%.3g" % scale if scale else "–",
            q.get("model") or "none", measured(q.get("time"))))


if __name__ == "__main__":
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        raise SystemExit(__doc__)
    main(sys.argv[1])
