#!/usr/bin/python3
"""Error versus cost of the soft-sphere engine against the event-driven reference, from the
tradeoff.json written by `shaker tradeoff`. Writes tradeoff.png and tradeoff.pdf beside it.

    python/plot_tradeoff.py OUT/tradeoff.json
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(path):
    with open(path) as f:
        data = json.load(f)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    quantities = ["temperature", "temperature_z", "pressure_internal", "collision_rate"]
    markers = {"temperature": "o", "temperature_z": "s", "pressure_internal": "^", "collision_rate": "D"}
    for q in quantities:
        xs, ys, es = [], [], []
        for p in data["soft"]:
            if "cost" not in p or q not in p.get("errors", {}):
                continue
            xs.append(p["cost"])
            ys.append(abs(p["errors"][q]["relative"]))
            es.append(p["errors"][q]["sigma"])
        if xs:
            ys = [max(y, 1e-5) for y in ys]
            lower = [min(e, 0.9 * y) for e, y in zip(es, ys)]  # log axis: clip at 10% of the point
            ax.errorbar(xs, ys, yerr=[lower, es], fmt=markers[q], ls="none", ms=5, capsize=2, label=q)
    ref = data["event_driven"]["cost"]
    ax.axvline(ref, color="k", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.annotate("event-driven (exact, statistical error only)", (ref, ax.get_ylim()[1]), rotation=90,
                va="top", ha="right", fontsize=8)
    ax.set_xlabel("cost (wall s per $\\tau_0$ per 1000 spheres)")
    ax.set_ylabel("|relative error| vs event-driven")
    s = data["scene"]
    ax.set_title(f"{s['geometry']} L={s['Lx']:g}, A={s['amplitude']:g}, N={s['N']}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    base = os.path.splitext(path)[0]
    fig.savefig(base + ".png", dpi=130)
    fig.savefig(base + ".pdf")


if __name__ == "__main__":
    main(sys.argv[1])
