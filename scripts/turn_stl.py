"""Turn an STL about its bounding-box centre, for tests of orientation independence.

    python3 scripts/turn_stl.py IN.stl OUT.stl --x 33 --y 17 [--z 0]

The rotations (degrees) are applied about x, then y, then z, in double precision; the corners
are then rounded to f32 as a binary STL stores them, which is what makes a turned flat face
only flat up to the rounding (docs/repair.md, "Turned parts"). The facet normals are
recomputed. Standard library only, so that it runs wherever python3 does.
"""

import argparse
import math
import struct


def read_triangles(path):
    """The triangles of a binary or ASCII STL, as lists of three (x, y, z) tuples."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if 84 + 50 * count == len(data):
            tris = []
            for i in range(count):
                v = struct.unpack_from("<9f", data, 84 + 50 * i + 12)
                tris.append([v[0:3], v[3:6], v[6:9]])
            return tris
    corners = [
        tuple(float(x) for x in line.split()[1:4])
        for line in data.decode("ascii", "replace").splitlines()
        if line.strip().startswith("vertex")
    ]
    if not corners or len(corners) % 3:
        raise SystemExit(f"{path}: neither a binary STL nor an ASCII one with whole facets")
    return [corners[i : i + 3] for i in range(0, len(corners), 3)]


def rotation(x_deg, y_deg, z_deg):
    """The 3x3 matrix of the turn about x, then y, then z."""

    def about(axis, deg):
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        i, j = [(1, 2), (2, 0), (0, 1)][axis]
        m = [[float(r == k) for k in range(3)] for r in range(3)]
        m[i][i], m[i][j], m[j][i], m[j][j] = c, -s, s, c
        return m

    def mul(a, b):
        return [[sum(a[r][k] * b[k][c] for k in range(3)) for c in range(3)] for r in range(3)]

    return mul(about(2, z_deg), mul(about(1, y_deg), about(0, x_deg)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input")
    ap.add_argument("output")
    for axis in "xyz":
        ap.add_argument(f"--{axis}", type=float, default=0.0, help=f"degrees about {axis}")
    args = ap.parse_args()
    tris = read_triangles(args.input)
    lo = [min(p[a] for t in tris for p in t) for a in range(3)]
    hi = [max(p[a] for t in tris for p in t) for a in range(3)]
    centre = [(lo[a] + hi[a]) / 2 for a in range(3)]
    m = rotation(args.x, args.y, args.z)

    def turn(p):
        d = [p[a] - centre[a] for a in range(3)]
        # Round through f32 here, so that the normal below is the stored corners' normal.
        return struct.unpack("<3f", struct.pack("<3f", *(sum(m[r][k] * d[k] for k in range(3)) for r in range(3))))

    out = bytearray(b"solidtex turn_stl".ljust(80, b" "))
    out += struct.pack("<I", len(tris))
    for t in tris:
        a, b, c = (turn(p) for p in t)
        u = [b[i] - a[i] for i in range(3)]
        v = [c[i] - a[i] for i in range(3)]
        n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        length = math.sqrt(sum(x * x for x in n)) or 1.0
        out += struct.pack("<12fH", *(x / length for x in n), *a, *b, *c, 0)
    with open(args.output, "wb") as f:
        f.write(out)


if __name__ == "__main__":
    main()
