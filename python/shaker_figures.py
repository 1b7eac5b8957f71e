#!/usr/bin/python3
"""Figures of docs/model.md "Figures", drawn from shaker output
files (H5MD, see docs/analysis.md) with matplotlib (Agg) and h5py from Debian's packages.

Every function takes run files (paths) and an output stem; it writes STEM.png and STEM.pdf and
returns the list of files written. Figures whose data are missing (for example no extremum of
h(r, t) was found in a tiny run) are still drawn, with a note, so that a study always produces
its full set of figures.

Units: sigma = m = g = 1 (lengths in sigma, times in tau0 = sqrt(sigma/g)).
"""
import json
import os

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import EllipseCollection  # noqa: E402
import numpy as np  # noqa: E402

import shaker_io  # noqa: E402

AMPLITUDES = {0.002: "A1", 0.005: "A2", 0.05: "A3"}


def amp_label(a):
    for v, name in AMPLITUDES.items():
        if abs(a - v) < 1e-12:
            return name
    return "A=%g" % a


class Run:
    """The parts of one run file the figures use."""

    def __init__(self, path):
        self.path = path
        io = shaker_io.load(path)  # typed scene, box, series and frames, any file layout
        self.io = io
        self.geometry = io.geometry
        self.lx, self.ly = float(io.box[0]), float(io.box[1])
        drv = io.scene.get("driving", {})
        self.a_i = float(drv["amplitude"])
        self.quench = "quench_to" in drv
        self.a_f = float(drv["quench_to"]) if self.quench else self.a_i
        self.omega = float(drv["omega"])
        self.series = {name: (sr.time, sr.value, sr.error) for name, sr in io.series.items()
                       if name in ("temperature", "temperature_z", "pressure_internal", "pressure_wall")}
        with h5py.File(path, "r") as f:
            R = "results/" if "results" in f else "observables/"  # files before /results
            self.h = None
            self.wide = None
            if R + "pair_correlation/value" in f:
                g = f[R + "pair_correlation"]
                self.h = dict(r=g["r"][()], t=g["time"][()], value=g["value"][()], error=g["error"][()],
                              offset=g["offset"][()])
                if "baseline/value" in g:
                    self.h["baseline"] = g["baseline/value"][()]
                    self.h["baseline_error"] = g["baseline/error"][()]
                if "wide/delta" in g:
                    w = g["wide"]
                    self.wide = dict(r=w["r"][()], lower=w["r_lower"][()], upper=w["r_upper"][()],
                                     t=g["time"][()], delta=w["delta"][()], error=w["delta_error"][()])
            self.rho_z = None
            if R + "density_profile/value" in f:
                self.rho_z = (f[R + "density_profile/z"][()], f[R + "density_profile/value"][()])
            self.sk = None
            if R + "structure_factor/value" in f:
                g = f[R + "structure_factor"]
                self.sk = (g["k"][()], g["value"][()], g["error"][()])
            self.dsf = None
            if R + "dynamic_structure_factor/value" in f:
                g = f[R + "dynamic_structure_factor"]
                self.dsf = (g["k"][()], g["omega"][()], g["value"][()], g["omega_peak"][()], g["found"][()])
            self.msd = None
            if R + "msd/value" in f:
                g = f[R + "msd"]
                self.msd = (g["time"][()], g["value"][()], g["error"][()], float(g["d"][()]))
            self.snapshots = []
            vor = io.frames.fields.get("voronoi_density")
            for i, t in enumerate(io.frames.time):
                self.snapshots.append((float(t), io.frames.position[i][:, :2], vor[i] if vor is not None else None))
            self.analysis = {}
            self.analysis_arrays = {}
            if "analysis" in f:
                a = f["analysis"]
                if "json" in a.attrs:
                    raw = a.attrs["json"]
                    self.analysis = json.loads(raw.decode() if isinstance(raw, bytes) else raw)

                def grab(name, obj):
                    if isinstance(obj, h5py.Dataset):
                        self.analysis_arrays[name] = obj[()]

                a.visititems(grab)

    @property
    def label(self):
        if self.quench:
            return "%s→%s" % (amp_label(self.a_i), amp_label(self.a_f))
        return amp_label(self.a_i)


def rebin(r, h, e, width, r_min):
    """Means of h over bins of `width` (sigma) for r >= r_min, errors combined in quadrature
    (independent bins): the tail of h(r) is read at a coarser resolution than it is stored."""
    sel = r >= r_min
    r, h, e = r[sel], h[sel], e[sel]
    if len(r) == 0:
        return r, h, e
    dr = r[1] - r[0] if len(r) > 1 else width
    m = max(1, int(round(width / dr)))
    n = len(r) // m
    if n == 0:
        return r, h, e
    r = r[: n * m].reshape(n, m).mean(axis=1)
    hh = h[: n * m].reshape(n, m).mean(axis=1)
    ee = np.sqrt((e[: n * m].reshape(n, m) ** 2).sum(axis=1)) / m
    return r, hh, ee


def save(fig, stem):
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    out = []
    for ext in ("png", "pdf"):
        path = "%s.%s" % (stem, ext)
        fig.savefig(path, dpi=120, bbox_inches="tight")
        out.append(path)
    plt.close(fig)
    return out


def note(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=9, color="0.4")


# ---------------------------------------------------------------- quenches (bulk)

def relaxation(runs, stem):
    """T(t) and P_int(t) after each quench with the fitted exponential / Haff laws."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for ax, name, ylabel in zip(axes, ("temperature", "pressure_internal"), ("T (m σ²/τ0²)", "P_int (m/τ0²)")):
        for k, r in enumerate(runs):
            if name not in r.series:
                continue
            t, v, e = r.series[name]
            c = "C%d" % (k % 10)
            ax.errorbar(t, v, yerr=e, fmt=".", ms=3, color=c, label=r.label, alpha=0.8)
            rel = r.analysis.get("relaxation", {}).get(name, {})
            model = rel.get("model")
            key = "relaxation/%s/%s" % (name, model)
            if model and key in r.analysis_arrays:
                # The law only where it was fitted (after a heating quench: from half the jump).
                tf = r.analysis_arrays["relaxation/%s/t" % name]
                keep = tf >= (rel.get("fit_from") or 0.0)
                ax.plot(tf[keep], r.analysis_arrays[key][keep], "-", color=c, lw=1)
        ax.set_yscale("log")
        ax.set_xscale("log")  # the early relaxation is fast: t < 5 would be squeezed on a linear axis
        ax.set_xlabel("t (τ0, log scale)")
        ax.set_ylabel(ylabel)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, ncol=2)
        else:
            note(ax, "no %s series in these runs" % ylabel.split()[0])
    fig.suptitle("Relaxation after the quench (lines: the better of the exponential and Haff fits, over the range fitted)")
    return save(fig, stem)


def snapshots(run, stem, max_points=200000):
    """Top views of the stored snapshots coloured by Voronoi local density."""
    snaps = run.snapshots
    n = max(1, len(snaps))
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 4 * min(2.5, run.ly / run.lx) if run.lx > 0 else 4),
                             squeeze=False)
    vmax = 1.0
    for ax, (t, xy, d) in zip(axes[0], snaps):
        sel = slice(None) if len(xy) <= max_points else slice(0, max_points)
        # Discs of diameter sigma in data units (top view of the spheres).
        n_disc = len(xy[sel])
        sc = EllipseCollection(np.ones(n_disc), np.ones(n_disc), np.zeros(n_disc), units="xy",
                               offsets=xy[sel], offset_transform=ax.transData, cmap="viridis",
                               linewidths=0)
        if d is not None:
            sc.set_array(np.asarray(d[sel]))
            sc.set_clim(0.2, vmax)
        else:
            sc.set_facecolor("0.3")
        ax.add_collection(sc)
        ax.set_aspect("equal")
        ax.set_xlim(0, run.lx)
        ax.set_ylim(0, run.ly)
        ax.set_title("%s, t = %g" % (run.label, t), fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    if not snaps:
        note(axes[0][0], "no snapshots stored")
    elif snaps[0][2] is not None:
        fig.colorbar(sc, ax=axes[0].tolist(), label="Voronoi local density ρ_i (σ⁻²)", shrink=0.8)
    return save(fig, stem)


def _log_r_axis(ax, r):
    """A log r axis labelled at 5, 10, 20, 50, ... sigma (plain numbers, not powers of ten)."""
    ax.set_xscale("log")
    ticks = [x for x in (2, 5, 10, 20, 50, 100, 200, 500, 1000)
             if len(r) and r.min() * 0.95 <= x <= r.max() * 1.05]
    if ticks:
        ax.set_xticks(ticks)
        ax.set_xticklabels([str(x) for x in ticks])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def _front_marks(run):
    """(t, r_E) of the front the analysis followed, by time."""
    a = run.analysis_arrays
    if "correlation/t" not in a:
        return {}
    return {float(t): (float(r), float(h)) for t, r, h in zip(a["correlation/t"], a["correlation/r_E"],
                                                               a["correlation/h_E"])}


def correlation_series(run, stem, r_min=1.0, curves=8):
    """The baseline h_I(r) and the change Delta h(r, t) = h(r, t) - h_I(r) after the quench on the
    wide bins, at up to `curves` times spread in log t, with the front's r_E marked; runs without
    a baseline: h(r, t) with its offset removed, as before."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), layout="constrained",
                             gridspec_kw=dict(width_ratios=[1, 1.6]))
    if run.h is None:
        note(axes[0], "no h(r, t) in this run")
        note(axes[1], "no h(r, t) in this run")
        return save(fig, stem)
    cmap = plt.get_cmap("plasma")
    r = run.h["r"]
    if run.wide is None:
        times = run.h["t"]
        for i, t in enumerate(times):
            h = run.h["value"][i] - run.h["offset"][i]
            c = cmap(i / max(1, len(times) - 1))
            axes[0].plot(r, h, color=c, lw=0.8, label="t = %.3g" % t)
            rb, hb, eb = rebin(r, h, run.h["error"][i], 0.5, 3.0)
            axes[1].plot(rb, hb, color=c, lw=0.8)
            axes[1].fill_between(rb, hb - eb, hb + eb, color=c, alpha=0.2, lw=0)
        axes[0].set_xlim(0, min(10, r[-1]))
        axes[0].set_ylabel("h(r, t) − offset")
        axes[1].set_ylabel("h(r, t) − offset (r ≥ 3σ, 0.5σ bins)")
    else:
        if "baseline" in run.h:
            axes[0].plot(r, run.h["baseline"], color="k", lw=0.9, label="h_I(r) before the quench")
            axes[0].plot(r, run.h["value"][-1], color=cmap(0.85), lw=0.8,
                         label="h(r, t = %.3g)" % run.h["t"][-1])
        axes[0].set_xlim(0, min(10, r[-1]))
        axes[0].set_ylabel("h(r)")
        w = run.wide
        times = w["t"]
        n = len(times)
        marks = _front_marks(run)
        # The front's own times where it has them (spread in log t), else any times.
        on_front = [i for i in range(n) if float(times[i]) in marks]
        pool = on_front if len(on_front) >= 3 else list(range(n))
        k = min(curves, len(pool))
        pick = sorted(set(pool[int(round(j))] for j in np.linspace(0, len(pool) - 1, k))) if k else []
        sel = w["r"] >= 5.0
        lo, hi = 0.0, 0.0
        for j, i in enumerate(pick):
            c = cmap(j / max(1, len(pick) - 1))
            d, e = w["delta"][i][sel], w["error"][i][sel]
            axes[1].plot(w["r"][sel], d, color=c, lw=0.9, label="t = %.3g τ0" % times[i])
            axes[1].fill_between(w["r"][sel], d - e, d + e, color=c, alpha=0.18, lw=0)
            far = w["r"][sel] >= 8.0
            if far.any():
                lo, hi = min(lo, (d - e)[far].min()), max(hi, (d + e)[far].max())
            m = marks.get(float(times[i]))
            if m:
                axes[1].plot([m[0]], [m[1]], "o", color=c, ms=5, mec="k", mew=0.5)
        if hi > lo:
            pad = 0.15 * (hi - lo)
            axes[1].set_ylim(lo - pad, hi + pad)
        axes[1].axhline(0, color="0.5", lw=0.5)
        _log_r_axis(axes[1], w["r"][sel])
        axes[1].set_ylabel("Δh(r, t) = h(r, t) − h_I(r)")
        front = run.analysis.get("correlation", {}).get("front")
        if not marks:
            axes[1].text(0.02, 0.95, "no significant front extremum", transform=axes[1].transAxes,
                         fontsize=8, va="top", color="0.3")
        elif front:
            axes[1].text(0.02, 0.95, "dots: r_E of the front (%s of Δh); y range set by r ≥ 8σ" % front,
                         transform=axes[1].transAxes, fontsize=8, va="top", color="0.3")
    for ax in axes:
        ax.set_xlabel("r / σ")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7, loc="upper right")
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.suptitle("Pair correlations after the quench %s (L = %g σ, %d realizations)" %
                 (run.label, run.lx, run.analysis.get("realizations", 0) or 0), fontsize=10)
    return save(fig, stem)


def extremum_scaling(runs, stem):
    """r_E versus t A_F ω and |h_E| versus r_E (log-log), with the Brownian lines."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    drawn = False
    markers = "osD^vP*X"
    for k, r in enumerate(runs):
        a = r.analysis_arrays
        c = "C%d" % (k % 10)
        # With several boxes of one quench the combined record (small box below its r_max).
        pre = "combined/" if "combined/correlation/t" in a else ""
        if pre + "correlation/t" in a and len(a[pre + "correlation/t"]) > 0:
            t, re, ree = a[pre + "correlation/t"], a[pre + "correlation/r_E"], a[pre + "correlation/r_E_error"]
            he, hee = np.abs(a[pre + "correlation/h_E"]), a[pre + "correlation/h_E_error"]
            x = t * r.a_f * r.omega
            lab = r.label + (" (boxes combined)" if pre else "")
            mk = markers[k % len(markers)]
            axes[0].errorbar(x, re, yerr=ree, fmt=mk, ms=3, color=c, label=lab)
            axes[1].errorbar(re, he, yerr=hee, fmt=mk, ms=3, color=c, label=lab)
            drawn = True
        if "brownian/t" in a and len(a["brownian/t"]) > 0:
            bt, rd, hd = a["brownian/t"], a["brownian/r_d"], np.abs(a["brownian/h_d_at_r_d"])
            ok = (rd >= 2.0) & (hd > 0)  # the diffusive law means nothing below a couple of σ
            axes[0].plot(bt[ok] * r.a_f * r.omega, rd[ok], "--", color=c, lw=0.8, label=r.label + " (Brownian)")
            axes[1].plot(rd[ok], hd[ok], "--", color=c, lw=0.8, label=r.label + " (Brownian)")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
    axes[0].set_xlabel("t A_F ω (σ, the plate's travel since the quench)")
    axes[0].set_ylabel("r_E (σ); dashed: r_D = (4 D_F t)^½")
    axes[1].set_xlabel("r_E (σ)")
    axes[1].set_ylabel("|h_E| (dimensionless); dashed: h_D(r_D)")
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, ncol=2)
    if not drawn:
        note(axes[0], "no significant extremum beyond r = 5σ")
    return save(fig, stem)


def collapse(runs, stem):
    """Rescaled collapse Δh / |h_E| versus r / r_E, one panel per quench."""
    n = max(1, len(runs))
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.3 * rows), squeeze=False, layout="constrained")
    for k, r in enumerate(runs):
        ax = axes[k // cols][k % cols]
        a = r.analysis_arrays
        pre = "combined/" if "combined/collapse/x" in a else ""
        if pre + "collapse/x" in a and a[pre + "collapse/x"].size > 0:
            cmap = plt.get_cmap("viridis")
            ts = a[pre + "collapse/t"]
            nt = len(ts)
            for i in range(nt):
                ax.plot(a[pre + "collapse/x"][i], a[pre + "collapse/y"][i], lw=0.8,
                        color=cmap(i / max(1, nt - 1)), label="t = %.3g τ0" % ts[i])
            ax.set_xlim(0, 3)
            ax.set_ylim(-1.5, 1.5)
            if nt <= 6:
                ax.legend(fontsize=6)
            else:  # a legend of a dozen times hides the curves: the colour scale in words
                ax.text(0.98, 0.04, "%d times, t = %.3g (dark) … %.3g τ0 (light)" % (nt, ts[0], ts[-1]),
                        transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.25",
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5), zorder=5)
            front = r.analysis.get("correlation", {}).get("front")
            if front:
                ax.text(0.98, 0.96, "front: %s of Δh" % front, transform=ax.transAxes, ha="right",
                        va="top", fontsize=7, color="0.25",
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5), zorder=5)
        else:
            note(ax, "no significant extremum of h beyond 5σ\nin this run: nothing to rescale\n(more realizations or a larger box)")
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_title(r.label, fontsize=9)
        ax.set_xlabel("r / r_E (dimensionless)")
        ax.set_ylabel("Δh / |h_E| (dimensionless)")
    for k in range(len(runs), rows * cols):
        axes[k // cols][k % cols].axis("off")
    return save(fig, stem)


# ---------------------------------------------------------------- steady states (bulk)

def steady_profiles(runs, stem):
    """Steady-state rho_z(z) and h(r) (time-averaged) at A1, A2, A3."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    for k, r in enumerate(runs):
        c = "C%d" % (k % 10)
        if r.rho_z is not None:
            axes[0].plot(r.rho_z[0], r.rho_z[1], "-", color=c, label=r.label)
        if r.h is not None:
            h = (r.h["value"] - r.h["offset"][:, None]).mean(axis=0)
            e = r.h["value"].std(axis=0) / np.sqrt(max(1, len(r.h["t"]))) if len(r.h["t"]) > 1 else r.h["error"][0]
            axes[1].plot(r.h["r"], h, "-", color=c, lw=0.8, label=r.label)
            rb, hb, eb = rebin(r.h["r"], h, e, 0.5, 3.0)
            axes[2].plot(rb, hb, "-", color=c, lw=0.8)
            axes[2].fill_between(rb, hb - eb, hb + eb, color=c, alpha=0.2, lw=0)
    axes[0].set_xlabel("z (σ): centre height above the bottom plate")
    axes[0].set_ylabel("ρ_z(z) (σ⁻²)")
    axes[1].set_xlim(0, 8)
    axes[1].set_xlabel("r (σ)")
    axes[1].set_ylabel("h(r) (dimensionless)")
    axes[2].axhline(0, color="0.5", lw=0.5)
    axes[2].set_xlabel("r (σ), r ≥ 3σ in 0.5σ bins")
    axes[2].set_ylabel("h(r) (dimensionless)")
    for ax, what in zip(axes, ("no ρ_z(z) in these runs\n(observers.density_profile_bins = 0)",
                               "no h(r) in these runs\n(observers.correlation_times empty)",
                               "no h(r) in these runs")):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        elif not ax.lines:
            note(ax, what)
    fig.suptitle("Steady states")
    return save(fig, stem)


def steady_dynamics(runs, stem):
    """S(k), S(k, omega) at the smallest k, and the MSD, at A1, A2, A3."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), layout="constrained")
    for k, r in enumerate(runs):
        c = "C%d" % (k % 10)
        if r.sk is not None:
            axes[0].errorbar(r.sk[0], r.sk[1], yerr=r.sk[2], fmt=".-", ms=3, lw=0.6, color=c, label=r.label)
        if r.dsf is not None and "temperature" in r.series:
            # Dimensionless: omega / (k v_T) and S k v_T, so that every amplitude fits one panel.
            kk, om, val, peak, found = r.dsf
            v_t = np.sqrt(max(1e-300, r.series["temperature"][1].mean()))
            sc = kk[0] * v_t
            axes[1].plot(om / sc, val[0] * sc, "-", color=c, lw=0.8, label="%s, kσ = %.3g" % (r.label, kk[0]))
            if found[0] > 0:
                axes[1].axvline(peak[0] / sc, color=c, ls=":", lw=0.8)
        if r.msd is not None:
            t, m, e, d = r.msd
            axes[2].plot(t[1:], m[1:], "-", color=c, label="%s, D = %.3g" % (r.label, d))
            axes[2].plot(t[1:], 4 * d * t[1:], ":", color=c, lw=0.8)
    axes[0].set_xlabel("k σ (dimensionless)")
    axes[0].set_ylabel("S(k) (dimensionless)")
    axes[1].set_xlim(0, 8)
    axes[1].set_xlabel("ω / (k v_T) (dimensionless)")
    axes[1].set_ylabel("S(k, ω) k v_T, smallest k")
    axes[1].set_title("dotted: the Brillouin peak, c_s / v_T", fontsize=8)
    axes[2].set_xscale("log")
    axes[2].set_yscale("log")
    axes[2].set_xlabel("t (τ0)")
    axes[2].set_ylabel("MSD (σ²); dotted: 4 D t")
    for ax, what in zip(axes, ("no S(k) in these runs", "no S(k, ω) in these runs", "no MSD in these runs")):
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            note(ax, what)
    return save(fig, stem)


# ---------------------------------------------------------------- slits

def slit_steady(runs, bulk_runs, stem):
    """T, P_int, P_wall versus 1/Lx with the fits Y_bulk (1 + a_Y/Lx); bulk runs at 1/Lx = 0."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    groups = {}
    for r in runs:
        groups.setdefault(r.a_i, []).append(r)
    for k, (a, group) in enumerate(sorted(groups.items())):
        c = "C%d" % (k % 10)
        res = group[0].analysis.get("slit_steady", {})
        for ax, name in zip(axes, ("temperature", "pressure_internal", "pressure_wall")):
            arr = group[0].analysis_arrays
            key = "slit_steady/%s/" % name
            if key + "lx" not in arr:
                continue
            lx, v, e = arr[key + "lx"], arr[key + "value"], arr[key + "error"]
            fit = res.get(name)
            # Each amplitude relative to its own bulk limit: A1 and A3 differ by 10^2 in T, the
            # slit's effect is a few per cent, so Y / Y_bulk on a linear axis shows it for all.
            ok = fit and fit["Y_bulk"]["value"] is not None
            y0 = fit["Y_bulk"]["value"] if ok else 1.0
            ax.errorbar(1 / lx, v / y0, yerr=e / y0, fmt="o", ms=4, color=c, label=amp_label(a))
            if ok and fit["a"]["value"] is not None:
                u = np.linspace(0, 1 / lx.min(), 50)
                ax.plot(u, 1 + fit["a"]["value"] * u, "-", color=c, lw=0.8)
            for b in bulk_runs:
                if abs(b.a_i - a) < 1e-12 and name in b.series and name != "pressure_wall":
                    t, bv, be = b.series[name]
                    ax.errorbar([0], [bv.mean() / y0], yerr=[bv.std() / np.sqrt(len(bv)) / y0], fmt="s",
                                color=c, mfc="none")
    # Linear axes: the slit's effect is a few per cent of Y_bulk, which a log axis flattens;
    # amplitudes far apart in scale share a panel as Y / Y_bulk.
    for ax, name in zip(axes, ("T / T_bulk", "P_int / P_int,bulk", "P_wall / P_wall,bulk")):
        ax.set_xlabel("σ / Lx")
        ax.set_ylabel(name + " (dimensionless)")
        ax.axhline(1, color="0.6", lw=0.5)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=8)
    else:
        note(axes[0], "no slit fits in these runs (run shaker analyze)")
    fig.suptitle("Slit steady states relative to the fitted bulk limit (lines: 1 + a_Y σ/Lx; open squares: bulk runs)")
    return save(fig, stem)


def slit_quench_series(runs, stem):
    """T, P_wall, Delta T, Delta P_wall versus t for several Lx (one quench protocol)."""
    runs = sorted(runs, key=lambda r: r.lx)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), layout="constrained")
    a = runs[0].analysis_arrays if runs else {}
    for k, r in enumerate(runs):
        c = plt.get_cmap("viridis")(k / max(1, len(runs) - 1))
        for ax, name in ((axes[0][0], "temperature"), (axes[0][1], "pressure_wall")):
            if name in r.series:
                t, v, e = r.series[name]
                ax.plot(t, v, "-", color=c, lw=0.8, label="Lx = %gσ" % r.lx)
        for ax, name in ((axes[1][0], "temperature"), (axes[1][1], "pressure_wall")):
            key = "slit_quench/delta_" + name
            if key in a and k < len(a[key]):
                ax.plot(a["slit_quench/t"], a[key][k], "-", color=c, lw=0.8, label="Lx = %gσ" % r.lx)
    for ax, name in ((axes[0][0], "temperature"), (axes[0][1], "pressure_wall")):
        key = "slit_quench/%s_inf" % name
        if key in a:
            ax.plot(a["slit_quench/t"], a[key], "k--", lw=1, label="Lx → ∞")
    te = runs[0].analysis.get("slit_quench", {}).get("t_E", []) if runs else []
    for k, item in enumerate(te):
        c = plt.get_cmap("viridis")(k / max(1, len(runs) - 1))
        for e in item["extrema"]:
            if e["t_E"] is not None:
                axes[1][1].axvline(e["t_E"], color=c, ls=":", lw=0.8)
    for ax, name in zip(axes.flat, ("T (m σ²/τ0²)", "P_wall (m/τ0²)", "ΔT = T(∞) − T(Lx) (m σ²/τ0²)",
                                    "ΔP_wall = P_wall(∞) − P_wall(Lx) (m/τ0²)")):
        ax.set_xlabel("t (τ0, log scale)")
        ax.set_xscale("log")  # the quench's early times
        ax.set_ylabel(name)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            note(ax, "no data (run shaker analyze on the slit runs)")
    for ax in axes[0]:
        ax.set_yscale("log")
    for ax in axes[1]:
        ax.axhline(0, color="0.5", lw=0.5)
    axes[1][1].set_title("dotted: t_E of the extrema", fontsize=8)
    fig.suptitle("Slit quench %s" % (runs[0].label if runs else ""))
    return save(fig, stem)


def slit_quench_scaling(groups, stem):
    """s_t, s_Y versus 1/Lx (per protocol and quantity) and a_Y versus a_t."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), layout="constrained")
    k = 0
    markers = "os^vD<>pPX*h"
    n_series = sum(1 for _, res in groups for q in ("temperature", "pressure_wall") if q in res)
    cmap = plt.get_cmap("tab20" if n_series > 10 else "tab10")
    for label, res in groups:
        for q in ("temperature", "pressure_wall"):
            if q not in res:
                continue
            # One colour and one marker per series (protocol and quantity).
            c = cmap(k % cmap.N)
            marker = markers[k % len(markers)]
            k += 1
            col = res[q].get("collapse", [])
            lx = np.array([x["lx"] for x in col])
            if len(lx) == 0:
                continue
            st = np.array([x["s_t"]["value"] for x in col], dtype=float)
            ste = np.array([x["s_t"]["error"] for x in col], dtype=float)
            sy = np.array([x["s_Y"]["value"] for x in col], dtype=float)
            sye = np.array([x["s_Y"]["error"] for x in col], dtype=float)
            name = "%s %s" % (label, "T" if q == "temperature" else "P_wall")
            axes[0].errorbar(1 / lx, st, yerr=ste, fmt=marker, ms=4, color=c, label=name)
            axes[1].errorbar(1 / lx, sy, yerr=sye, fmt=marker, ms=4, color=c, label=name)
            u = np.linspace(0, 1 / lx.min(), 20)
            for ax, key in ((axes[0], "a_t"), (axes[1], "a_Y")):
                fit = res[q].get(key)
                if fit and fit["value"] is not None:
                    ax.plot(u, fit["intercept"] + fit["value"] * u, "-", color=c, lw=0.8)
            at, ay = res[q].get("a_t"), res[q].get("a_Y")
            if at and ay and at["value"] is not None and ay["value"] is not None:
                axes[2].errorbar([at["value"]], [ay["value"]], xerr=[at["error"] or 0], yerr=[ay["error"] or 0],
                                 fmt=marker, color=c, label=name)
    axes[0].set_xlabel("σ / Lx")
    axes[0].set_ylabel("s_t (dimensionless)")
    axes[1].set_xlabel("σ / Lx")
    axes[1].set_ylabel("s_Y (dimensionless)")
    axes[2].set_xlabel("a_t (σ)")
    axes[2].set_ylabel("a_Y (σ)")
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:  # one legend for all panels, beside them, not over the data
        axes[2].legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7,
                       frameon=False)
    for ax in axes:
        if not ax.get_legend_handles_labels()[0] and not ax.lines:
            note(ax, "no collapse fits (too few Lx or no significant signal)")
    fig.suptitle("Scaling collapse Y(t/s_t, Lx) = s_Y Y(t, ∞)")
    return save(fig, stem)


def slit_quench_te(groups, stem):
    """Times t_E of the extrema of Delta P_wall versus Lx."""
    fig, ax = plt.subplots(figsize=(5.5, 4), layout="constrained")
    drawn = False
    for k, (label, res) in enumerate(groups):
        c = "C%d" % (k % 10)
        xs, ys, es = [], [], []
        for item in res.get("t_E", []):
            for e in item["extrema"]:
                if e["t_E"] is not None:
                    xs.append(item["lx"])
                    ys.append(e["t_E"])
                    es.append(e["t_E_error"] or 0)
        if xs:
            ax.errorbar(xs, ys, yerr=es, fmt="o", color=c, label=label)
            drawn = True
    ax.set_xscale("log")
    ax.set_xlabel("Lx (σ)")
    ax.set_ylabel("t_E (τ0): extrema of ΔP_wall")
    if drawn:
        ax.legend(fontsize=8)
    else:
        note(ax, "no significant extremum of ΔP_wall")
    return save(fig, stem)


# ---------------------------------------------------------------- slit stress profiles
def _stress_profile(path):
    """The stress profile of one run file (docs/analysis.md, stress profile), or None."""
    with h5py.File(path, "r") as f:
        R = "results/" if "results" in f else "observables/"  # files before /results
        if R + "stress_profile/x" not in f:
            return None
        g = f[R + "stress_profile"]
        p = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
        p["balance"] = {k: float(g["balance"][k][()]) for k in g["balance"]} if "balance" in g else {}
        return p


def slit_stress_profiles(runs, stem):
    """P_xx(x) and P_yy(x) across the slit, kinetic, collisional and total, for every Lx at
    each amplitude, with P_wall as a line (momentum balance: the total P_xx(x) is uniform and
    equals P_wall). One figure per amplitude, STEM_A1.png/.pdf, ...; returns the files."""
    groups = {}
    for r in runs:
        if r.geometry == "slit" and not r.quench:
            groups.setdefault(r.a_i, []).append(r)
    out = []
    styles = (("kinetic", "--", "C0"), ("collisional", ":", "C1"), ("total", "-", "C3"))
    for a, group in sorted(groups.items()):
        group = sorted(group, key=lambda r: r.lx)
        n = len(group)
        fig, axes = plt.subplots(2, n, figsize=(3.3 * n + 0.6, 6.2), sharey="row", squeeze=False)
        for col, r in enumerate(group):
            p = _stress_profile(r.path)
            for row, comp in enumerate(("xx", "yy")):
                ax = axes[row][col]
                if p is None:
                    note(ax, "no stress profile")
                    continue
                x = p["x"]
                if "pressure_wall" in p:
                    pw, pe = float(p["pressure_wall"]), float(p["pressure_wall_error"])
                    ax.axhspan(pw - pe, pw + pe, color="0.85", lw=0)
                    ax.axhline(pw, color="k", lw=0.8, label="P_wall")
                for part, ls, c in styles:
                    v, e = p["%s_%s" % (comp, part)], p["%s_%s_error" % (comp, part)]
                    ax.plot(x, v, ls, color=c, lw=1.0, label=part)
                    if part == "total":
                        ax.fill_between(x, v - e, v + e, color=c, alpha=0.25, lw=0)
                ax.set_xlim(0, r.lx)
                ax.set_ylim(bottom=0)
                if row == 1:
                    ax.set_xlabel("x / σ")
                if col == 0:
                    ax.set_ylabel("P_%s(x)  (m / τ0²)" % comp)
            title = "Lx = %gσ" % r.lx
            if p is not None and p["balance"]:
                b = p["balance"]
                title += "\n⟨P_xx⟩ − P_wall = %.2g ± %.1g" % (b["residual"], b["residual_error"])
            axes[0][col].set_title(title, fontsize=9)
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        handles, labels = axes[0][0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="center", ncol=len(labels), fontsize=9,
                       bbox_to_anchor=(0.5, 0.925), frameon=False)
        fig.suptitle("Pressure tensor across the slit at %s (total = kinetic + collisional; band: "
                     "±1 s.e.)" % amp_label(a), y=0.975)
        out += save(fig, "%s_%s" % (stem, amp_label(a)))
    return out


# ---------------------------------------------------------------- sound (bulk steady)

def _measured(d, key):
    """(value, error) of a measured JSON entry, or None."""
    m = d.get(key)
    if not isinstance(m, dict) or m.get("value") is None:
        return None
    return float(m["value"]), float(m.get("error") or 0.0)


def sound_dispersion(runs, stem):
    """Per amplitude: the phase velocity c(k) = omega_B/k of every |k| shell with its error, the
    relaxation-model fit (gamma fixed from the amplitude steps), c_0 from the model (= c_s) and
    from dP/drho, c_inf; right axis in units of A omega. Bottom row: the half difference of the
    paired +-5 % amplitude steps, D(t) = (T_up - T_down)/2, and its exponential fit (gamma)."""
    n = max(1, len(runs))
    # The legends go below the c(k) panels, where they cover no data.
    fig, axes = plt.subplots(2, n, figsize=(4.8 * n, 10.0), squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": [1.0, 0.75]})
    for col, r in enumerate(runs):
        ax, bx = axes[0][col], axes[1][col]
        snd = r.analysis.get("sound", {})
        arr = r.analysis_arrays
        aw = r.a_i * r.omega
        k = arr.get("sound/k")
        title = "%s (Aω = %g σ/τ0)" % (r.label, aw)
        if k is None or len(k) == 0:
            note(ax, "no sound peak found")
        else:
            c, ce = arr["sound/c"], arr["sound/c_error"]
            fit = snd.get("model_fit") or {}
            k_fit = snd.get("k_fit_max")
            inside = k <= k_fit if k_fit is not None else np.ones_like(k, dtype=bool)
            kl = k_fit * snd["mean_free_path"] if k_fit is not None else None
            ax.errorbar(k[inside], c[inside], yerr=ce[inside], fmt="o", ms=3.5, color="C0",
                        label="c(k) = ω_B/k, fitted shells")
            if (~inside).any():
                ax.errorbar(k[~inside], c[~inside], yerr=ce[~inside], fmt="o", ms=3.5, mfc="white",
                            color="C0", label="shells beyond kℓ = %.2g" % (kl or 0))
            c0 = _measured(snd, "c_0_model")
            if "sound/model_k" in arr:
                # Where c_0 is not determined the curve is drawn only over the measured shells:
                # its k -> 0 end means nothing there.
                mk, mc = arr["sound/model_k"], arr["sound/model_c"]
                keep = mk >= (0 if c0 else float(k.min()))
                ax.plot(mk[keep], mc[keep], "-", color="C1", lw=1.2,
                        label="relaxation model (χ²/ν = %.2g)" % fit.get("chi2_per_dof", 0))
            else:
                ax.text(0.03, 0.97, "no model fit: needs γ and ≥ 3 shells with kℓ ≤ %.2g" % (kl or 0),
                        transform=ax.transAxes, ha="left", va="top", fontsize=7, color="0.4")
            x_left = -0.06 * float(k.max())
            if c0:
                ax.errorbar([0.0], [c0[0]], yerr=[c0[1]], fmt="s", ms=5, color="C1", capsize=3,
                            label="c₀ model = c_s: %.3g ± %.2g" % c0)
            elif _measured(snd, "c_0_squared_model"):
                ax.plot([], [], " ", label="c₀ model not determined here (ωτ ≫ 1 at every\n"
                        "shell): c₀² = %.2g ± %.2g (σ/τ0)²" % _measured(snd, "c_0_squared_model"))
            ct = _measured(snd, "c_0_thermo")
            if ct:
                ax.errorbar([x_left / 2], [ct[0]], yerr=[ct[1]], fmt="D", ms=5, color="C3", capsize=3,
                            label="c₀ = √(dP/dρ): %.3g ± %.2g" % ct)
                ax.axhline(ct[0], color="C3", ls="--", lw=0.7)
            ci = _measured(snd, "c_inf")
            if ci:
                ax.axhline(ci[0], color="C2", ls=":", lw=1.0, label="c_∞ = %.3g ± %.2g" % ci)
            ax.set_xlim(x_left, 1.08 * float(k.max()))
            if aw > 0:
                sec = ax.secondary_yaxis("right", functions=(lambda v, a=aw: v / a, lambda u, a=aw: u * a))
                sec.set_ylabel("c / (Aω)")
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), frameon=False)
        g = _measured(snd, "gamma")
        if g:
            title += "\nγ = %.3g ± %.2g τ0⁻¹ (1/γ = %.3g τ0)" % (g[0], g[1], 1 / g[0])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("k σ")
        ax.set_ylabel("c (σ/τ0)")
        t = arr.get("sound/step_t")
        if t is None:
            note(bx, "no amplitude-step runs")
        else:
            d = arr["sound/step_signal"]
            de = arr.get("sound/step_signal_error")
            if de is not None and len(de) == len(d):
                bx.fill_between(t, d - de, d + de, color="C0", alpha=0.3, lw=0)
            bx.plot(t, d, "-", color="C0", lw=0.8, label="(T_up − T_down)/2")
            if "sound/step_fit" in arr:
                bx.plot(t, arr["sound/step_fit"], "-", color="C1", lw=1.2, label="exponential fit")
            bx.legend(fontsize=7, loc="lower right")
        bx.set_xlabel("t / τ0 after the step A → A(1 ± 5 %)")
        bx.set_ylabel("D(t) (m σ²/τ0²)")
    fig.suptitle("Sound in the driven gas: dispersion c(k) and its k → 0 limit")
    return save(fig, stem)
