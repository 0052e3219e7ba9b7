#!/usr/bin/env python3
"""Writes the seed corpus of the fuzz targets (fuzz/corpus/<target>/).

Headers come from ../shared/data (header bytes only, never the large data) and
from small `crease synth` / `crease extract` outputs; the decoder and extract
seeds are small synthetic volumes in the byte layout each target expects.
Usage: fuzz/make_corpus.py CREASE_BINARY SHARED_DATA_DIR
"""
import gzip, hashlib, math, os, subprocess, sys, tempfile

crease, shared = sys.argv[1], sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))


def put(target, data):
    d = os.path.join(here, "corpus", target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, hashlib.sha1(data).hexdigest()[:16]), "wb") as f:
        f.write(data)


def header_part(data, limit=4096):
    """NRRD bytes up to and including the blank line (the attached header)."""
    i = data.find(b"\n\n")
    return data[: i + 2] if i >= 0 else data[:limit]


def sphere(d, lo=20, hi=200):
    c = [(n - 1) / 2 for n in d]
    r = min(d) / 3
    out = bytearray()
    for z in range(d[2]):
        for y in range(d[1]):
            for x in range(d[0]):
                dist = math.dist((x, y, z), c)
                t = max(0.0, min(1.0, r + 0.5 - dist))
                out.append(int(lo + (hi - lo) * t))
    return bytes(out)


tmp = tempfile.mkdtemp()
run = lambda *a: subprocess.run([crease, *a], cwd=tmp, check=True, capture_output=True)
run("synth", "box", "--dims", "8,7,6", "--dtype", "u8", "-o", "a.nhdr")
run("synth", "block", "--dims", "10,9,8", "--rotate", "30,20,0", "-o", "b.mhd")
run("synth", "cylinder", "--dims", "6,6,5", "--dtype", "f32", "--endian", "big", "-o", "c.mha")
run("synth", "octahedron", "--dims", "9,9,9", "--dtype", "u8", "--compress", "gzip", "-o", "d.nhdr")
run("synth", "flange", "--dims", "7,7,7", "--dtype", "i16", "--compress", "zstd", "-o", "e.nhdr")
run("synth", "box", "--dims", "8,8,8", "--spacing", "1,1,1.5", "-o", "f.nrrd")
run("synth", "box", "--dims", "12,12,10", "--rotate", "45,45,0", "-o", "g.nhdr")
run("gradients", "g.nhdr", "-o", "gg.nhdr", "--quiet")
run("extract", "g.nhdr", "--iso", "15500", "-o", "m.ply", "--quiet")
run("extract", "g.nhdr", "--iso", "15500", "-o", "n.ply", "--quiet", "--method", "mc")
read = lambda n: open(os.path.join(tmp, n), "rb").read()

# NRRD headers.
for n in ["a.nhdr", "d.nhdr", "e.nhdr", "g.nhdr", "gg.nhdr"]:
    put("nrrd_header", read(n))
put("nrrd_header", header_part(read("f.nrrd")))
for root, _, files in os.walk(shared):
    for n in sorted(files):
        if n.endswith(".nhdr") or n in ("cube3D.A10x.nrrd", "cube3D.A10x.grad.nrrd", "saddleA.4x.nrrd"):
            with open(os.path.join(root, n), "rb") as f:
                put("nrrd_header", header_part(f.read(4096)))
put("nrrd_header", b"NRRD0005\ntype: short\ndimension: 3\nsizes: 4 3 2\nendian: big\n"
    b"encoding: gz\nspace directions: (0.5,0,0) (0,-2,0) (0,0,3)\nspace origin: (1,2,3)\n"
    b"byte skip: -1\nline skip: 2\nkey:=value\n\n")

# MetaImage headers.
put("metaimage_header", read("b.mhd"))
put("metaimage_header", read("c.mha")[:400])
put("metaimage_header", b"ObjectType = Image\nNDims = 3\nDimSize = 4 3 2\nElementType = MET_SHORT\n"
    b"ElementSpacing = 0.5 0.5 1\nOffset = 1 2 3\nBinaryDataByteOrderMSB = True\n"
    b"CompressedData = True\nHeaderSize = -1\nElementNumberOfChannels = 1\nElementDataFile = LOCAL\n")

# PLY.
put("ply_reader", read("m.ply"))
put("ply_reader", read("n.ply")[:3000])
put("ply_reader", b"ply\nformat ascii 1.0\ncomment x\nelement vertex 4\nproperty float x\n"
    b"property float y\nproperty float z\nproperty uchar sharp\nelement face 2\n"
    b"property list uchar int vertex_indices\nend_header\n0 0 0 0\n1 0 0 1\n0 1 0 2\n1 1 0 0\n"
    b"3 0 1 2\n4 1 3 2 0\n")
put("ply_reader", b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\n"
    b"property double y\nproperty double z\nelement face 1\nproperty list uint uint vertex_indices\n"
    b"end_header\n" + bytes(72) + b"\x00\x00\x00\x03" + bytes(4) + b"\x00\x00\x00\x01\x00\x00\x00\x02")

# gzip / zstd slice decoding: 4 layout bytes (dtype|endian, dims-2) + stream.
for dims in [(4, 3, 2), (5, 5, 5), (8, 7, 6)]:
    vol = sphere(dims)
    pre = bytes([0, dims[0] - 2, dims[1] - 2, dims[2] - 2])
    put("nrrd_gzip", pre + gzip.compress(vol))
    put("nrrd_gzip", bytes([2]) + pre[1:] + gzip.compress(vol + vol))  # uint16
    zst = subprocess.run(["zstd", "-q", "-c", "--check"], input=vol, capture_output=True, check=True).stdout
    put("raw_zstd", pre + zst)
put("nrrd_gzip", bytes([0, 0, 0, 0]) + gzip.compress(bytes(4)) + gzip.compress(bytes(4)))

# extract: 3 dims bytes (d-2), isovalue byte, flags byte, u8 samples.
for dims in [(6, 6, 6), (8, 7, 5), (9, 9, 9), (3, 2, 4)]:
    vol = sphere(dims)
    for flags in [0, 1, 2, 4, 8, 16 | 32]:
        put("extract", bytes([dims[0] - 2, dims[1] - 2, dims[2] - 2, 110, flags]) + vol)
