"""The rotating drum's bed, from grainflow's VTK frames and from a LAMMPS dump.

  drum_angle.py init FRAMES_DIR OUT.data        grainflow's step-0 frame as a LAMMPS data file
  drum_angle.py compare FRAMES_DIR DUMP TMIN DT  the free surface's angle and the centre of
                                                 mass, per code, over the frames from TMIN s
  drum_angle.py angle FRAMES_DIR TMIN DT         the same for grainflow's frames alone

The angle: in 3 mm bins along x, the highest sphere top; a line fitted through the central
60 % of the surface; atan of its slope. The centre of mass is mass-weighted, relative to the
drum's axis (x, z) = (0.05, 0.05). Standard library only.
"""
import glob
import math
import os
import re
import struct
import sys

AXIS_X, AXIS_Z = 0.05, 0.05


def read_vtp(path):
    """The appended raw arrays of one grainflow piece: name -> list of values or tuples."""
    data = open(path, "rb").read()
    head_end = data.index(b"<AppendedData")
    head = data[:head_end].decode()
    start = data.index(b"_", head_end) + 1
    arrays = {}
    pattern = r'<DataArray type="(\w+)" Name="(\w+)" NumberOfComponents="(\d+)" format="appended" offset="(\d+)"'
    for m in re.finditer(pattern, head):
        ty, name, nc, off = m.group(1), m.group(2), int(m.group(3)), int(m.group(4))
        p = start + off
        nbytes = struct.unpack_from("<Q", data, p)[0]
        fmt = {"Float64": "d", "Int64": "q", "Int32": "i", "UInt32": "I"}[ty]
        size = struct.calcsize(fmt)
        vals = struct.unpack_from("<%d%s" % (nbytes // size, fmt), data, p + 8)
        arrays[name] = [vals[i * nc:(i + 1) * nc] for i in range(len(vals) // nc)] if nc > 1 else list(vals)
    return arrays


def grainflow_frame(frames, step):
    """(ids, radii, positions) of every piece of one step."""
    ids, r, x = [], [], []
    for path in sorted(glob.glob(os.path.join(frames, "step%09d_block*.vtp" % step))):
        a = read_vtp(path)
        ids += a["id"]
        r += a["radius"]
        x += a["Points"]
    return ids, r, x


def grainflow_steps(frames):
    names = glob.glob(os.path.join(frames, "step*_block*.vtp"))
    return sorted({int(os.path.basename(n)[4:13]) for n in names})


def lammps_frames(path):
    """step -> (radii, positions) from a `dump custom ... id radius x y z`."""
    out = {}
    with open(path) as f:
        while True:
            line = f.readline()
            if not line:
                return out
            if line.startswith("ITEM: TIMESTEP"):
                step = int(f.readline())
                f.readline()
                n = int(f.readline())
                for _ in range(4):
                    f.readline()
                cols = f.readline().split()[2:]
                ir, ix, iy, iz = (cols.index(c) for c in ("radius", "x", "y", "z"))
                r, x = [], []
                for _ in range(n):
                    v = f.readline().split()
                    r.append(float(v[ir]))
                    x.append((float(v[ix]), float(v[iy]), float(v[iz])))
                out[step] = (r, x)


def measure(r, x, bin_width=0.003, central=0.6):
    """(surface angle in degrees, centre of mass x and z relative to the axis, in m)."""
    tops = {}
    for ri, p in zip(r, x):
        dx, top = p[0] - AXIS_X, p[2] - AXIS_Z + ri
        b = math.floor(dx / bin_width)
        if b not in tops or top > tops[b][1]:
            tops[b] = (dx, top)
    keys = sorted(tops)
    lo, hi = keys[0] * bin_width, (keys[-1] + 1) * bin_width
    centre, half = 0.5 * (lo + hi), 0.5 * central * (hi - lo)
    pts = [tops[k] for k in keys if abs((k + 0.5) * bin_width - centre) <= half]
    mx = sum(p[0] for p in pts) / len(pts)
    mz = sum(p[1] for p in pts) / len(pts)
    slope = sum((p[0] - mx) * (p[1] - mz) for p in pts) / sum((p[0] - mx) ** 2 for p in pts)
    m = [ri ** 3 for ri in r]
    total = sum(m)
    com_x = sum(mi * (p[0] - AXIS_X) for mi, p in zip(m, x)) / total
    com_z = sum(mi * (p[2] - AXIS_Z) for mi, p in zip(m, x)) / total
    return math.degrees(math.atan(slope)), com_x, com_z


def mean_sd(v):
    m = sum(v) / len(v)
    sd = math.sqrt(sum((a - m) ** 2 for a in v) / (len(v) - 1)) if len(v) > 1 else 0.0
    return m, sd


def write_init(frames, out):
    ids, r, x = grainflow_frame(frames, 0)
    order = sorted(range(len(ids)), key=lambda k: ids[k])
    with open(out, "w") as f:
        f.write("grainflow's initial state (step 0)\n\n%d atoms\n1 atom types\n\n" % len(ids))
        f.write("0.0 0.1 xlo xhi\n0.0 0.02 ylo yhi\n0.0 0.1 zlo zhi\n\nAtoms # sphere\n\n")
        for k in order:
            # id type diameter density x y z, exact to the bit (repr of a float round-trips)
            f.write("%d 1 %r 2500 %r %r %r\n" % ((ids[k] + 1, 2 * r[k]) + tuple(x[k])))


def compare(frames, dump, tmin, dt):
    runs = {
        "grainflow": {s: grainflow_frame(frames, s)[1:] for s in grainflow_steps(frames)},
    }
    if dump is not None:
        runs["LAMMPS"] = lammps_frames(dump)
    for name, by_step in runs.items():
        figures = [measure(*by_step[s]) for s in sorted(by_step) if s * dt >= tmin - 1e-9]
        angle = mean_sd([f[0] for f in figures])
        com_x = mean_sd([f[1] * 1e3 for f in figures])
        com_z = mean_sd([f[2] * 1e3 for f in figures])
        print("%-9s %2d frames from t = %.2f s: surface %.2f ± %.2f°, centre of mass "
              "x %.2f ± %.2f mm, z %.2f ± %.2f mm from the axis"
              % ((name, len(figures), tmin) + angle + com_x + com_z))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "init":
        write_init(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 6 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]))
    elif len(sys.argv) == 5 and sys.argv[1] == "angle":
        compare(sys.argv[2], None, float(sys.argv[3]), float(sys.argv[4]))
    else:
        sys.exit(__doc__)
