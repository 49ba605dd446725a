#!/usr/bin/env python3
"""Write a LAMMPS data file (atom_style sphere) for the grainflow block-settle scene.

Usage: make_block_data.py nx ny nz out.data

Sphere centres are written as exact decimal strings, (2i+1)*5e-4 m, so that
LAMMPS' strtod gives the correctly rounded double of 0.5e-3, 1.5e-3, ...
(the same value a Rust `"0.0095".parse::<f64>()` gives).  LAMMPS' own
`lattice`/`create_atoms` computes i*1e-3 + 0.5e-3 in floating point, which is
off by one ulp for some i (e.g. 0.0095, 0.0135, 0.0185).
Box: [0, nx e-3] x [0, ny e-3] x [0, nz e-3 + 10e-3]; diameter 1e-3, density 2500.
"""
import sys


def coord(i):
    # exact decimal (i + 0.5) * 1e-3 == (2i+1) * 5e-4
    return f"{(2 * i + 1) * 5}e-4"


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    nx, ny, nz = (int(a) for a in sys.argv[1:4])
    out = sys.argv[4]
    n = nx * ny * nz
    with open(out, "w") as f:
        f.write(f"grainflow block_settle {nx}x{ny}x{nz} (make_block_data.py)\n\n")
        f.write(f"{n} atoms\n1 atom types\n\n")
        f.write(f"0 {nx}e-3 xlo xhi\n0 {ny}e-3 ylo yhi\n0 {nz + 10}e-3 zlo zhi\n\n")
        f.write("Atoms # sphere\n\n")
        aid = 0
        # id order: x fastest, then y, then z (bottom layer first)
        for k in range(nz):
            zk = coord(k)
            for j in range(ny):
                yj = coord(j)
                for i in range(nx):
                    aid += 1
                    # atom-ID atom-type diameter density x y z
                    f.write(f"{aid} 1 1e-3 2500 {coord(i)} {yj} {zk}\n")


if __name__ == "__main__":
    main()
