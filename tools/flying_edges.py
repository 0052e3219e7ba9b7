#!/usr/bin/env python3
"""The peer a user would run instead of crease: VTK's vtkFlyingEdges3D (fast
marching cubes, no gradients, no sharp features) on the same NRRD file, its
mesh written as binary PLY like crease's.

Usage: tools/flying_edges.py VOLUME.nhdr ISO THREADS [RUNS] [--load numpy|reader]

--load numpy (default): the raw samples the fastest way a Python user loads
  them, np.memmap of the NRRD's data file wrapped as vtkImageData without a copy
  (numpy_support.numpy_to_vtk(deep=False)); detached headers (.nhdr + raw data
  file, encoding raw) only.
--load reader: vtkNrrdReader, VTK's own reader (slower: it copies the file
  through its pipeline).

Prints one JSON line: median load, contour, write and total wall seconds of
RUNS runs (default 5, the interpreter's start-up and imports left out), and the
triangle count. Needs the `vtk` and `numpy` wheels (pip install vtk numpy).
"""
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np
import vtk
from vtk.util import numpy_support

NRRD_TYPES = {
    "uchar": "u1", "uint8": "u1", "unsigned char": "u1", "uint8_t": "u1",
    "char": "i1", "int8": "i1", "signed char": "i1", "int8_t": "i1",
    "ushort": "u2", "uint16": "u2", "unsigned short": "u2", "uint16_t": "u2",
    "short": "i2", "int16": "i2", "signed short": "i2", "int16_t": "i2",
    "uint": "u4", "uint32": "u4", "unsigned int": "u4", "uint32_t": "u4",
    "int": "i4", "int32": "i4", "signed int": "i4", "int32_t": "i4",
    "float": "f4", "double": "f8",
}


def nrrd_header(path):
    """The fields of a detached NRRD header (.nhdr) that the numpy load needs."""
    fields = {}
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#") or line.startswith("NRRD"):
                continue
            if ":=" in line:
                continue
            key, _, value = line.partition(":")
            fields[key.strip().lower()] = value.strip()
    if fields.get("encoding", "raw") != "raw":
        sys.exit(f"{path}: --load numpy reads raw encoding only (use --load reader)")
    data = fields.get("data file") or fields.get("datafile")
    if not data:
        sys.exit(f"{path}: --load numpy needs a detached header (use --load reader)")
    data = os.path.join(os.path.dirname(path), data)
    dims = [int(v) for v in fields["sizes"].split()]
    kind = NRRD_TYPES[fields["type"]]
    endian = "<" if fields.get("endian", "little") == "little" else ">"
    dtype = np.dtype(kind if kind in ("u1", "i1") else endian + kind)
    spacing = [1.0, 1.0, 1.0]
    if "spacings" in fields:
        spacing = [float(v) for v in fields["spacings"].split()]
    elif "space directions" in fields:
        text = fields["space directions"].replace("(", " ").replace(")", " ")
        vals = [float(v) for v in text.replace(",", " ").split()]
        spacing = [abs(vals[0]), abs(vals[4]), abs(vals[8])]
    skip = int(fields.get("byte skip", 0))
    return data, dims, dtype, spacing, skip


def load_numpy(path):
    """vtkImageData over an np.memmap of the samples (no copy)."""
    data, dims, dtype, spacing, skip = nrrd_header(path)
    arr = np.memmap(data, dtype=dtype, mode="r", offset=skip, shape=(dims[2], dims[1], dims[0]))
    if not dtype.isnative:
        arr = arr.astype(dtype.newbyteorder("="))  # VTK needs native order: a copy
    flat = arr.reshape(-1)
    img = vtk.vtkImageData()
    img.SetDimensions(*dims)
    img.SetSpacing(*spacing)
    scalars = numpy_support.numpy_to_vtk(flat, deep=False)
    img.GetPointData().SetScalars(scalars)
    return img, (arr, flat, scalars)  # keep the buffers alive


def load_reader(path):
    reader = vtk.vtkNrrdReader()
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput(), reader


def once(path, iso, threads, load, out):
    smp = vtk.vtkSMPTools()
    smp.SetBackend("STDThread")
    smp.Initialize(threads)
    t0 = time.perf_counter()
    img, keep = load_numpy(path) if load == "numpy" else load_reader(path)
    t1 = time.perf_counter()
    fe = vtk.vtkFlyingEdges3D()
    fe.SetInputData(img)
    fe.SetValue(0, iso)
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOff()
    fe.Update()
    t2 = time.perf_counter()
    writer = vtk.vtkPLYWriter()
    writer.SetFileName(out)
    writer.SetFileTypeToBinary()
    writer.SetInputConnection(fe.GetOutputPort())
    writer.Write()
    t3 = time.perf_counter()
    del keep
    return t1 - t0, t2 - t1, t3 - t2, t3 - t0, fe.GetOutput().GetNumberOfCells()


def main():
    args = sys.argv[1:]
    load = "numpy"
    if "--load" in args:
        i = args.index("--load")
        load = args[i + 1]
        del args[i:i + 2]
    if load not in ("numpy", "reader"):
        sys.exit("--load must be numpy or reader")
    path, iso, threads = args[0], float(args[1]), int(args[2])
    runs = int(args[3]) if len(args) > 3 else 5
    with tempfile.TemporaryDirectory() as d:
        rs = [once(path, iso, threads, load, os.path.join(d, "fe.ply")) for _ in range(runs)]
    med = lambda k: statistics.median(r[k] for r in rs)
    print(json.dumps({"threads": threads, "load": load, "load_s": med(0), "contour_s": med(1),
                      "write_s": med(2), "total_s": med(3), "totals": [r[3] for r in rs],
                      "triangles": rs[0][4], "backend": vtk.vtkSMPTools().GetBackend(),
                      "vtk": vtk.vtkVersion.GetVTKVersion()}))


if __name__ == "__main__":
    main()
