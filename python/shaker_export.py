#!/usr/bin/python3
"""Exports the frames of a shaker output file for viewers and analysis tools:

    /usr/bin/python3 python/shaker_export.py RUN.h5 --format gsd|xyz|lammps-dump [--out PATH]

(what `shaker export` runs). Every stored frame goes out with its box, positions, velocities
and per-particle fields (e.g. voronoi_density):

- gsd: HOOMD-blue's GSD through the gsd library (Debian python3-gsd). GSD puts the box's centre
  at the origin, so positions are shifted by -L/2 in each direction; GSD stores them in single
  precision. Time goes to log/shaker/time, per-particle fields to log/particles/<name>.
  OVITO, HOOMD-blue, MDAnalysis and freud read it.
- xyz: extended XYZ (one block per frame: N, a comment line with Lattice, Properties, Time,
  Step, pbc), positions in the box frame [0, L), 17 significant digits. OVITO, ASE and
  MDAnalysis (positions) read it.
- lammps-dump: a LAMMPS text dump (ITEM: TIMESTEP = step ... ITEM: ATOMS id type x y z vx vy vz
  ...; time = step x 1e-6 tau0),
  box bounds [0, L] with boundary flags pp pp ff (ff for the slit's walls in x). OVITO and
  MDAnalysis (format LAMMPSDUMP) read it.

Units stay shaker's reduced units (sigma = m = g = 1, tau0), which these formats do not record.
"""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import shaker_io  # noqa: E402

FORMATS = {"gsd": ".gsd", "xyz": ".xyz", "lammps-dump": ".dump"}


def export_gsd(run, out):
    import gsd.hoomd

    fr = run.frames
    frame_type = getattr(gsd.hoomd, "Frame", None) or gsd.hoomd.Snapshot
    diameter = float(run.scene.get("particles", {}).get("diameter", 1.0))
    mass = float(run.scene.get("particles", {}).get("mass", 1.0))
    with gsd.hoomd.open(out, mode="wb" if not hasattr(gsd.hoomd, "Frame") else "w") as traj:
        for i in range(len(fr)):
            box = fr.box[i]
            s = frame_type()
            s.configuration.step = int(max(0, fr.step[i]))
            s.configuration.dimensions = 3
            s.configuration.box = [box[0], box[1], box[2], 0, 0, 0]
            n = fr.position.shape[1]
            s.particles.N = n
            s.particles.types = ["A"]
            s.particles.typeid = np.zeros(n, dtype=np.uint32)
            s.particles.position = (fr.position[i] - 0.5 * box).astype(np.float32)
            s.particles.velocity = fr.velocity[i].astype(np.float32)
            s.particles.diameter = np.full(n, diameter, dtype=np.float32)
            s.particles.mass = np.full(n, mass, dtype=np.float32)
            s.log["shaker/time"] = np.array([fr.time[i]], dtype=np.float64)
            for name, v in fr.fields.items():
                s.log["particles/" + name] = np.asarray(v[i], dtype=np.float64)
            traj.append(s)


def _xyz_frame(fr, i, pbc):
    box = fr.box[i]
    names = sorted(fr.fields)
    props = "species:S:1:pos:R:3:velo:R:3" + "".join(":%s:R:1" % n for n in names)
    lines = ["%d" % fr.position.shape[1],
             'Lattice="%.17g 0 0 0 %.17g 0 0 0 %.17g" Properties=%s Time=%.17g Step=%d pbc="%s"'
             % (box[0], box[1], box[2], props, fr.time[i], fr.step[i], pbc)]
    cols = [fr.position[i], fr.velocity[i]] + [fr.fields[n][i][:, None] for n in names]
    data = np.hstack(cols)
    fmt = " ".join(["%.17g"] * data.shape[1])
    lines += ["A " + fmt % tuple(row) for row in data]
    return "\n".join(lines) + "\n"


def export_xyz(run, out):
    fr = run.frames
    b = list(fr.boundary) + ["none"] * 3
    pbc = " ".join("T" if x == "periodic" else "F" for x in b[:3])
    with open(out, "w") as f:
        for i in range(len(fr)):
            f.write(_xyz_frame(fr, i, pbc))


def export_lammps_dump(run, out):
    fr = run.frames
    b = list(fr.boundary) + ["none"] * 3
    flags = " ".join("pp" if x == "periodic" else "ff" for x in b[:3])
    names = sorted(fr.fields)
    with open(out, "w") as f:
        for i in range(len(fr)):
            box = fr.box[i]
            n = fr.position.shape[1]
            f.write("ITEM: TIMESTEP\n%d\nITEM: NUMBER OF ATOMS\n%d\n" % (fr.step[i], n))
            f.write("ITEM: BOX BOUNDS %s\n" % flags)
            for k in range(3):
                f.write("0 %.17g\n" % box[k])
            f.write("ITEM: ATOMS id type x y z vx vy vz%s\n" % "".join(" " + m for m in names))
            ids = np.arange(1, n + 1)[:, None]
            data = np.hstack([fr.position[i], fr.velocity[i]] + [fr.fields[m][i][:, None] for m in names])
            fmt = " ".join(["%.17g"] * data.shape[1])
            for j in range(n):
                f.write("%d 1 " % ids[j, 0] + fmt % tuple(data[j]) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file", help="shaker output (.h5)")
    ap.add_argument("--format", required=True, choices=sorted(FORMATS))
    ap.add_argument("--out", help="output path (default: FILE with the format's extension)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing output")
    args = ap.parse_args(argv)
    out = args.out or os.path.splitext(args.file)[0] + FORMATS[args.format]
    if os.path.exists(out) and not args.overwrite:
        sys.exit("shaker export: '%s' exists; pass --overwrite to replace it" % out)
    run = shaker_io.load(args.file)
    if len(run.frames) == 0:
        sys.exit("shaker export: '%s' holds no frames (/particles/all/position)" % args.file)
    tmp = out + ".tmp"
    try:
        {"gsd": export_gsd, "xyz": export_xyz, "lammps-dump": export_lammps_dump}[args.format](run, tmp)
        os.replace(tmp, out)
    except BaseException as e:  # a failed write (full disk): no partial file, the old one intact
        if os.path.exists(tmp):
            os.remove(tmp)
        if isinstance(e, OSError):
            sys.exit("shaker export: cannot write '%s': %s (nothing written; '%s' untouched)" % (tmp, e, out))
        raise
    print("shaker export: %d frames of %d spheres -> %s" % (len(run.frames), run.frames.position.shape[1], out),
          file=sys.stderr)
    print(out)


if __name__ == "__main__":
    main()
