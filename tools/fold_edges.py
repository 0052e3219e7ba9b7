#!/usr/bin/env python3
"""Folded triangles as an edge PLY, to see where they are.

Usage: CREASE_DUMP_FOLDS=folds.txt crease extract VOL --truth T.json -o mesh.ply ...
       tools/fold_edges.py mesh.ply folds.txt folds.ply [--list]
       crease render mesh.ply --edges folds.ply -o folds.png
The dump (one line per folded triangle: three output vertex ids, their sharp
classes) comes from the truth scoring of `extract --truth`; the mesh must be the
binary PLY that run wrote. --list also prints each triangle's corners (x, y, z,
class).
"""
import struct
import sys


def read_vertices(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    head = data[:end].decode()
    n = int(head.split("element vertex ")[1].split()[0])
    return [struct.unpack_from("<fffB", data, end + 13 * i) for i in range(n)]


def main(argv):
    if len(argv) < 3:
        sys.exit(__doc__)
    verts = read_vertices(argv[0])
    tris = [tuple(map(int, line.split()[:3])) for line in open(argv[1]) if line.strip()]
    ids = sorted({v for t in tris for v in t})
    index = {v: i for i, v in enumerate(ids)}
    edges = sorted({(min(t[a], t[(a + 1) % 3]), max(t[a], t[(a + 1) % 3]))
                    for t in tris for a in range(3)})
    with open(argv[2], "wb") as out:
        out.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(ids)}\n"
                   "property float x\nproperty float y\nproperty float z\n"
                   "property uchar sharp\nproperty uchar degree\n"
                   f"element edge {len(edges)}\nproperty int vertex1\nproperty int vertex2\n"
                   "end_header\n").encode())
        for v in ids:
            out.write(struct.pack("<fffBB", *verts[v][:3], verts[v][3], 2))
        for a, b in edges:
            out.write(struct.pack("<ii", index[a], index[b]))
    if "--list" in argv[3:]:
        for t in tris:
            print([tuple(round(c, 2) for c in verts[v][:3]) + (verts[v][3],) for v in t])
    print(f"{len(tris)} folded triangles, {len(edges)} edges -> {argv[2]}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
