#!/usr/bin/env python3
"""The peer a user would run instead of crease: VTK's vtkFlyingEdges3D (fast
marching cubes, no gradients, no sharp features) on the same NRRD file.

Usage: tools/flying_edges.py VOLUME.nhdr ISO THREADS [RUNS]
Prints one JSON line: median read, contour and total wall seconds of RUNS runs
(default 5), and the triangle count. Needs the `vtk` wheel (pip install vtk).
"""
import json
import statistics
import sys
import time

import vtk


def once(path, iso, threads):
    smp = vtk.vtkSMPTools()
    smp.SetBackend("STDThread")
    smp.Initialize(threads)
    t0 = time.perf_counter()
    reader = vtk.vtkNrrdReader()
    reader.SetFileName(path)
    reader.Update()
    t1 = time.perf_counter()
    fe = vtk.vtkFlyingEdges3D()
    fe.SetInputConnection(reader.GetOutputPort())
    fe.SetValue(0, iso)
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOff()
    fe.Update()
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, t2 - t0, fe.GetOutput().GetNumberOfCells()


def main():
    path, iso, threads = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    runs = int(sys.argv[4]) if len(sys.argv) > 4 else 5
    rs = [once(path, iso, threads) for _ in range(runs)]
    med = lambda k: statistics.median(r[k] for r in rs)
    print(json.dumps({"threads": threads, "read_s": med(0), "contour_s": med(1),
                      "total_s": med(2), "triangles": rs[0][3],
                      "backend": vtk.vtkSMPTools().GetBackend(),
                      "vtk": vtk.vtkVersion.GetVTKVersion()}))


if __name__ == "__main__":
    main()
