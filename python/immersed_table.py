#!/usr/bin/python3
"""Markdown tables of an immersed-body study's headline (docs/immersed.md, "Results"):

    /usr/bin/python3 python/immersed_table.py DIR      # DIR of shaker study immersed-steady | immersed-quench | inclusions
"""
import json
import os
import sys

AMP = {0.002: "A1", 0.005: "A2", 0.05: "A3"}


def pm(v, digits=3):
    if v is None:
        return "-"
    value, error = v
    return "%.*g ± %.2g" % (digits, value, error)


def main(directory):
    with open(os.path.join(directory, "headline.json")) as f:
        h = json.load(f)
    kind = h["study"]
    if kind == "immersed-steady":
        for e in h["results"]:
            c = e["direct_vs_slit_difference"]
            print("%s (W_out = %g): a_Pwall = %.3f; direct vs slit difference chi2 = %.1f / %d; "
                  "largest D = %g: net zero within 3 errors: %s\n"
                  % (AMP.get(e["amplitude"], e["amplitude"]), e["W_out"], e["a_Pwall"] or 0, c["chi2"],
                     c["dof"], e["largest_D"], e["largest_D_net_zero_within_3_errors"]))
            print("| D | net P_out - P_in (direct) | z | slits P_wall(W_out) - P_wall(D) | slit fit B (1/W_out - 1/D) |")
            print("|---|---|---|---|---|")
            for r in e["rows"]:
                print("| %g | %s | %.1f | %s | %s |" % (r["D"], pm(r["net"]), r["significance"],
                                                       pm(r.get("slit_difference")), pm(r.get("slit_fit_prediction"))))
            print()
    elif kind == "immersed-quench":
        print("| quench | D | peak of \\|ΔP(t)\\| (t, value) | direct vs slit difference chi2 / bins |")
        print("|---|---|---|---|")
        for e in h["results"]:
            q = "%s→%s" % (AMP.get(e["A_I"]), AMP.get(e["A_F"]))
            for r in e["rows"]:
                p, c = r["peak"], r["direct_vs_slit_difference"]
                print("| %s | %g | t = %g: %.3g ± %.2g | %.1f / %d |" % (q, r["D"], p["t"], p["value"], p["error"],
                                                                        c["chi2"], c["dof"]))
    elif kind == "inclusions":
        print("| amplitude | R | gap h | force (> 0: together) | z |")
        print("|---|---|---|---|---|")
        for e in h["results"]:
            for r in e["rows"]:
                print("| %s | %g | %g | %s | %.1f |" % (AMP.get(e["amplitude"]), e["radius"], r["gap"],
                                                      pm(r["attraction"]), r["significance"]))
    else:
        raise SystemExit("not an immersed-body study: %s" % kind)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1])
