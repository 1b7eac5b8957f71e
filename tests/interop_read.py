#!/usr/bin/python3
"""Reads a shaker output and its exports with the field's own readers and prints what they
see as JSON (for tests/test_interop.cpp, which compares it with shaker's own reader):

    interop_read.py RUN.h5 [RUN.gsd] [RUN.xyz] [RUN.dump]

h5md: MDAnalysis's H5MD reader (convert_units=False: shaker's units are reduced units);
gsd: gsd.hoomd; xyz: MDAnalysis's XYZ reader (positions) and the extended-XYZ columns parsed
from the text (velocities, fields); dump: MDAnalysis's LAMMPS dump reader.
"""
import json
import sys
import warnings

warnings.filterwarnings("ignore")
import MDAnalysis as mda  # noqa: E402
import numpy as np  # noqa: E402


def frames_of(trajectory, velocities=True):
    out = []
    for ts in trajectory:
        f = {"time": float(ts.time), "position": ts.positions.astype(float).ravel().tolist()}
        if ts.dimensions is not None:
            f["box"] = [float(x) for x in ts.dimensions[:3]]
            f["angles"] = [float(x) for x in ts.dimensions[3:]]
        if velocities and ts.has_velocities:
            f["velocity"] = ts.velocities.astype(float).ravel().tolist()
        if "step" in ts.data:
            f["step"] = int(ts.data["step"])
        out.append(f)
    return out


def h5md(path):
    import h5py
    with h5py.File(path, "r") as f:
        n = f["particles/all/position/value"].shape[1]
    u = mda.Universe.empty(n, trajectory=False)
    u.load_new(path, format="H5MD", convert_units=False)
    return frames_of(u.trajectory)


def gsd_read(path):
    import gsd.hoomd
    out = []
    with gsd.hoomd.open(path, "rb") as t:
        for s in t:
            out.append({"step": int(s.configuration.step), "box": [float(x) for x in s.configuration.box[:3]],
                        "time": float(s.log["shaker/time"][0]),
                        "position": s.particles.position.astype(float).ravel().tolist(),
                        "velocity": s.particles.velocity.astype(float).ravel().tolist(),
                        "fields": {k[len("particles/"):]: np.asarray(v, dtype=float).tolist()
                                   for k, v in s.log.items() if k.startswith("particles/")}})
    return out


def xyz(path):
    u = mda.Universe(path)
    mda_frames = frames_of(u.trajectory, velocities=False)
    # The extended-XYZ columns MDAnalysis does not read, from the text.
    text = open(path).read().splitlines()
    i, k = 0, 0
    while i < len(text):
        n = int(text[i])
        comment = text[i + 1]
        props = comment.split("Properties=")[1].split()[0].split(":")
        names = props[0::3]
        widths = [int(w) for w in props[2::3]]
        rows = np.array([[float(x) for x in line.split()[1:]] for line in text[i + 2:i + 2 + n]])
        col, cols = 0, {}
        for name, w in zip(names, widths):
            if name == "species":
                continue
            cols[name] = rows[:, col:col + w]
            col += w
        f = mda_frames[k]
        f["position_text"] = cols["pos"].ravel().tolist()
        f["velocity"] = cols["velo"].ravel().tolist()
        f["fields"] = {m: v.ravel().tolist() for m, v in cols.items() if m not in ("pos", "velo")}
        f["lattice"] = [float(x) for x in comment.split('Lattice="')[1].split('"')[0].split()]
        f["time"] = float(comment.split("Time=")[1].split()[0])
        i += n + 2
        k += 1
    return mda_frames


def dump(path):
    from MDAnalysis.coordinates.LAMMPS import DumpReader
    return frames_of(DumpReader(path))


def main(paths):
    out = {}
    for p in paths:
        if p.endswith(".h5"):
            out["h5md"] = h5md(p)
        elif p.endswith(".gsd"):
            out["gsd"] = gsd_read(p)
        elif p.endswith(".xyz"):
            out["xyz"] = xyz(p)
        elif p.endswith(".dump"):
            out["dump"] = dump(p)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1:])
