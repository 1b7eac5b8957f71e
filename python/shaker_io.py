#!/usr/bin/python3
"""Reads a shaker output file (H5MD) into numpy arrays and typed values.

    import shaker_io
    run = shaker_io.load("bulk.h5")
    run.scene["driving"]["amplitude"]        # 0.05 (float), run.scene["particles"]["N"] (int)
    t, T, dT = run.series["temperature"].time, .value, .error    # ensemble time series
    run.result("pair_correlation")["value"]  # any ensemble result under /results
    run.frames.position[-1]                  # the final frame, [N][3], z above the bottom plate
    run.frames.box[-1]                       # [Lx, Ly, Lz]
    run.frames.fields["voronoi_density"]     # per-particle fields stored with the frames

Units: sigma = m = g = 1, times in tau0 = sqrt(sigma / g) (docs/model.md); `unit(path)` gives
the unit attribute of any dataset. Files written before shaker stored z in the box frame (no
/h5md/modules/units) are read with their z shifted by Lz/2, so that both read the same.

Needs h5py and numpy (Debian: python3-h5py, python3-numpy; run with /usr/bin/python3).
"""
import json

import h5py
import numpy as np


def _text(v):
    """An attribute as str (fixed-length strings come back as bytes)."""
    if isinstance(v, (bytes, np.bytes_)):
        return v.decode("utf-8")
    if isinstance(v, np.ndarray) and v.dtype.kind in "SO":
        return [_text(x) for x in v.tolist()]
    return v


def _value(v):
    """An attribute as a plain Python value: str, bool, int, float or list of floats."""
    v = _text(v)
    if isinstance(v, np.ndarray):
        if v.shape == ():
            return v.item()
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


class Series:
    """One time series /results/<name>: step, time, value, error (zeros when absent)."""

    def __init__(self, group):
        self.time = group["time"][()]
        self.value = group["value"][()]
        self.error = group["error"][()] if "error" in group else np.zeros_like(self.value)
        self.step = group["step"][()] if "step" in group else None
        self.unit = _text(group["value"].attrs.get("unit", "")) if "value" in group else ""
        self.attrs = {k: _value(v) for k, v in group["value"].attrs.items()}

    def __repr__(self):
        return "Series(%d samples, unit %r)" % (len(self.time), self.unit)


class Frames:
    """The stored frames of realization 0 (/particles/all): time [n], step [n],
    position [n][N][3], velocity [n][N][3], box [n][3] (edges), boundary, fields {name: [n][N]}."""

    def __init__(self, f, z_shift):
        g = f["particles/all"] if "particles/all" in f else None
        self.boundary = []
        self.time = np.zeros(0)
        self.step = np.zeros(0, dtype=np.int64)
        self.position = np.zeros((0, 0, 3))
        self.velocity = np.zeros((0, 0, 3))
        self.box = np.zeros((0, 3))
        self.fields = {}
        if g is None:
            return
        if "box" in g:
            self.boundary = _text(g["box"].attrs.get("boundary", np.array([])))
        if "position" not in g:
            return
        self.time = g["position/time"][()]
        self.step = g["position/step"][()]
        self.position = g["position/value"][()]
        if z_shift:
            self.position = self.position.copy()
            self.position[:, :, 2] += z_shift
        self.velocity = g["velocity/value"][()] if "velocity" in g else np.zeros_like(self.position)
        edges = g["box/edges"] if "box" in g and "edges" in g["box"] else None
        if isinstance(edges, h5py.Group):
            e = edges["value"][()]
            self.box = np.array([np.diag(m) if m.ndim == 2 else m for m in e])
        elif edges is not None:  # older files: one static edges vector
            self.box = np.tile(edges[()], (len(self.time), 1))
        for name, item in g.items():
            if name in ("position", "velocity", "box") or not isinstance(item, h5py.Group):
                continue
            if "value" in item:
                self.fields[name] = item["value"][()]

    def __len__(self):
        return len(self.time)

    def __repr__(self):
        n = self.position.shape[1] if self.position.ndim == 3 else 0
        return "Frames(%d frames of %d spheres, fields %s)" % (len(self), n, sorted(self.fields))


class Run:
    """Everything of one output file that a figure or an analysis needs."""

    def __init__(self, path):
        self.path = path
        with h5py.File(path, "r") as f:
            self.scene_toml = _text(f["parameters/scene_toml"][()]) if "parameters/scene_toml" in f else ""
            self.scene = {}
            if "parameters" in f:
                def walk(g, out):
                    for k, v in g.attrs.items():
                        out[k] = _value(v)
                    for k, item in g.items():
                        if isinstance(item, h5py.Group):
                            walk(item, out.setdefault(k, {}))
                walk(f["parameters"], self.scene)
                self.scene = _legacy_types(self.scene)
            geometry = self.scene.get("geometry", {})
            lz = float(geometry.get("Lz", 2.0))
            new_layout = "h5md/modules/units" in f
            self.frames = Frames(f, 0.0 if new_layout else 0.5 * lz)
            self.series = {}
            root = "results" if "results" in f else "observables"
            if root in f:
                for name, g in f[root].items():
                    if isinstance(g, h5py.Group) and "time" in g and "value" in g and \
                            g["time"].shape[:1] == g["value"].shape[:1] and g["time"].ndim == 1:
                        self.series[name] = Series(g)
            self.summary = {}
            if "summary_json" in f.attrs:
                self.summary = json.loads(_text(f.attrs["summary_json"]))
            self.analysis = {}
            self.analysis_arrays = {}
            if "analysis" in f:
                a = f["analysis"]
                if "json" in a.attrs:
                    self.analysis = json.loads(_text(a.attrs["json"]))

                def grab(name, obj):
                    if isinstance(obj, h5py.Dataset):
                        self.analysis_arrays[name] = obj[()]

                a.visititems(grab)
            self.attrs = {k: _value(v) for k, v in f.attrs.items()}

    # -- convenience --------------------------------------------------------------------------
    @property
    def geometry(self):
        return self.scene.get("geometry", {}).get("kind", "bulk")

    @property
    def box(self):
        """[Lx, Ly, Lz] of the scene."""
        g = self.scene.get("geometry", {})
        lx = g.get("L", g.get("Lx"))
        ly = g.get("L", g.get("Ly"))
        return np.array([float(lx), float(ly), float(g.get("Lz", 2.0))])

    def result(self, name):
        """Every dataset of /results/<name> as {relative path: array}."""
        out = {}
        with h5py.File(self.path, "r") as f:
            g = f[("results/" if "results" in f else "observables/") + name]
            if isinstance(g, h5py.Dataset):
                return {"": g[()]}

            def grab(n, obj):
                if isinstance(obj, h5py.Dataset):
                    out[n] = obj[()]

            g.visititems(grab)
        return out

    def unit(self, path):
        """The unit attribute of the dataset at `path` ('' when it has none)."""
        with h5py.File(self.path, "r") as f:
            return _text(f[path].attrs.get("unit", ""))

    def __repr__(self):
        return "Run(%r: %s, %d series, %r)" % (self.path, self.geometry, len(self.series), self.frames)


def _legacy_types(scene):
    """Files written before /parameters carried types stored every value as TOML text."""
    def conv(v):
        if not isinstance(v, str):
            return v
        s = v.strip()
        if s.startswith('"') and s.endswith('"'):
            return s[1:-1]
        if s in ("true", "false"):
            return s == "true"
        if s.startswith("["):
            inner = s[1:-1].strip()
            return [float(x) for x in inner.split(",")] if inner else []
        try:
            return int(s)
        except ValueError:
            pass
        try:
            return float(s)
        except ValueError:
            return v

    return {k: (_legacy_types(v) if isinstance(v, dict) else conv(v)) for k, v in scene.items()}


def load(path):
    """The run stored in `path` (a shaker output file)."""
    return Run(path)


if __name__ == "__main__":
    import sys

    for p in sys.argv[1:]:
        r = load(p)
        print(r)
        for name, s in sorted(r.series.items()):
            print("  %-20s %s" % (name, s))
