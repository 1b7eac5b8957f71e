#!/usr/bin/python3
"""Figures of the immersed-body studies (docs/immersed.md), drawn from a study directory's
analysis.json (written by `shaker study immersed-steady | immersed-quench | inclusions`).

    draw(directory, kind) -> list of files written (DIR/figures/*.png and *.pdf)

Sign conventions: the net pressure on the plates is outer face minus inner face (> 0 pushes
them together); a cylinder pair's force is (F_0 - F_1) . u / 2 along the line from cylinder 0
to 1 (> 0 pushes them together).
"""
import json
import os

import numpy as np

import shaker_figures as sf

plt = sf.plt


def _ve(m):
    return m["value"], m["error"]


def steady_net(analysis, stem):
    entries = analysis.get("immersed_steady", [])
    fig, axes = plt.subplots(1, max(1, len(entries)), figsize=(4.2 * max(1, len(entries)), 3.6),
                             squeeze=False)
    for ax, e in zip(axes[0], entries):
        rows = e["rows"]
        d = np.array([r["D"] for r in rows], float)
        net = np.array([_ve(r["net"]) for r in rows]).reshape(-1, 2)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.errorbar(d, net[:, 0], net[:, 1], fmt="o", color="C0", capsize=2,
                    label="plates, direct: $P_{out} - P_{in}$")
        sd = [(r["D"],) + _ve(r["slit_difference"]) for r in rows if "slit_difference" in r]
        if sd:
            sd = np.array(sd)
            ax.errorbar(sd[:, 0] * 1.04, sd[:, 1], sd[:, 2], fmt="s", color="C1", capsize=2, mfc="none",
                        label="slits: $P_{wall}(W_{out}) - P_{wall}(D)$")
        fp = [(r["D"],) + _ve(r["slit_fit_prediction"]) for r in rows if "slit_fit_prediction" in r]
        if fp:
            fp = np.array(fp)
            ax.plot(fp[:, 0], fp[:, 1], "-", color="C2", label="slit fit $B(1/W_{out} - 1/D)$")
            ax.fill_between(fp[:, 0], fp[:, 1] - fp[:, 2], fp[:, 1] + fp[:, 2], color="C2", alpha=0.2)
        ax.set_xscale("log")
        ax.set_xlabel("inner gap D (σ)")
        ax.set_ylabel("net pressure on a plate (m/τ0²)\n> 0: pushed together")
        ax.set_title("%s, $W_{out}$ = %g σ" % (sf.amp_label(e["amplitude"]), e["W_out"]))
        if not rows:
            sf.note(ax, "no plate runs")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return sf.save(fig, stem)


def quench_series(entry, stem):
    rows = entry["rows"]
    fig, axes = plt.subplots(1, max(1, len(rows)), figsize=(4.2 * max(1, len(rows)), 3.6), squeeze=False,
                             sharey=True)
    for ax, r in zip(axes[0], rows):
        net = r["net"]
        t = np.array(net["t"])
        err = np.array(net["error"]) if net["error"] else np.zeros_like(t)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.plot(t, net["value"], color="C0", label="plates, direct")
        ax.fill_between(t, np.array(net["value"]) - err, np.array(net["value"]) + err, color="C0", alpha=0.25)
        for key, color, text in (("slit_difference", "C1", "slits: $P_w(W_{out}) - P_w(D)$"),
                                 ("slit_extrapolated_delta", "C2", "slits: $P_w(\\infty) - P_w(D)$")):
            if key in r:
                s = r[key]
                ax.plot(s["t"], s["value"], color=color, lw=1, label=text)
        ax.set_xscale("symlog", linthresh=1.0)
        ax.set_xlabel("t after the quench (τ0)")
        ax.set_title("%s→%s, D = %g σ" % (sf.amp_label(entry["A_I"]), sf.amp_label(entry["A_F"]), r["D"]))
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("ΔP(t) = $P_{out} - P_{in}$ (m/τ0²)")
    fig.tight_layout()
    return sf.save(fig, stem)


def inclusion_force(analysis, stem):
    entries = analysis.get("inclusions", [])
    fig, ax = plt.subplots(figsize=(5, 3.8))
    ax.axhline(0, color="0.6", lw=0.8)
    for k, e in enumerate(entries):
        rows = e["rows"]
        h = np.array([r["gap"] for r in rows], float)
        f = np.array([_ve(r["attraction"]) for r in rows]).reshape(-1, 2)
        ax.errorbar(h * (1 + 0.03 * k), f[:, 0], f[:, 1], fmt="o-", capsize=2, ms=4,
                    label="%s, R = %g σ" % (sf.amp_label(e["amplitude"]), e["radius"]))
    ax.set_xscale("log")
    ax.set_xlabel("gap between the cylinders' surfaces h (σ)")
    ax.set_ylabel("force pushing them together (mσ/τ0²)")
    if not entries:
        sf.note(ax, "no cylinder runs")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return sf.save(fig, stem)


def draw(directory, kind):
    with open(os.path.join(directory, "analysis.json")) as f:
        analysis = json.load(f)
    fig_dir = os.path.join(directory, "figures")
    os.makedirs(fig_dir, exist_ok=True)
    out = []
    if kind == "immersed-steady":
        out += steady_net(analysis, os.path.join(fig_dir, "immersed_net_pressure_vs_D"))
    elif kind == "immersed-quench":
        for e in analysis.get("immersed_quench", []):
            name = "immersed_quench_%s_to_%s" % (sf.amp_label(e["A_I"]), sf.amp_label(e["A_F"]))
            out += quench_series(e, os.path.join(fig_dir, name))
    elif kind == "inclusions":
        out += inclusion_force(analysis, os.path.join(fig_dir, "inclusions_force_vs_gap"))
    return out
