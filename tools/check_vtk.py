#!/usr/bin/env python3
"""Reads crease's .vtp mesh, .vtp sharp edges and .stl with VTK's own readers
(vtkXMLPolyDataReader, vtkSTLReader: what ParaView uses) and checks their
counts against the reference .ply, as `crease info --json` and the extract
report give them. Needs the `vtk` Python package (`pip install vtk`).

Usage: tools/check_vtk.py [--crease BIN] [--keep DIR] [FILES...]
Without FILES it synthesises a rotated stepped block and extracts it; with
FILES (MESH.ply MESH.vtp MESH.stl [EDGES.vtp REPORT.json]) it checks those.
Prints one line per check and OK at the end; exits 1 on a mismatch.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

try:
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError:
    sys.exit("check_vtk: the vtk Python package is missing (pip install vtk)")

FAILED = []


def check(what, got, want):
    ok = got == want
    print(f"{'ok  ' if ok else 'FAIL'} {what}: {got}" + ("" if ok else f" (expected {want})"))
    if not ok:
        FAILED.append(what)


def read_xml(path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    if r.GetErrorCode() != 0:
        FAILED.append(f"{path}: reader error {r.GetErrorCode()}")
    return r.GetOutput()


def make_files(crease, d):
    vol = os.path.join(d, "part.nhdr")
    subprocess.run([crease, "synth", "block", "--dims", "48,48,40", "--spacing", "1,1,1.5",
                    "--rotate", "45,45,0", "--noise", "100", "-o", vol],
                   check=True, stderr=subprocess.DEVNULL)
    files = [os.path.join(d, f) for f in
             ("part.ply", "part.vtp", "part.stl", "edges.vtp", "report.json")]
    ply, vtp, stl, edges, report = files
    subprocess.run([crease, "extract", vol, "--iso", "15500", "-o", ply, "--quiet",
                    "--edges", edges, "--report", report], check=True)
    for out in (vtp, stl):
        subprocess.run([crease, "extract", vol, "--iso", "15500", "-o", out, "--quiet"],
                       check=True)
    return files


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crease", default=shutil.which("crease") or "target/release/crease")
    ap.add_argument("--keep", help="write the generated files here instead of a temp dir")
    ap.add_argument("files", nargs="*")
    a = ap.parse_args()
    print(f"VTK {vtk.vtkVersion.GetVTKVersion()}")
    d = a.keep or tempfile.mkdtemp(prefix="check_vtk-")
    os.makedirs(d, exist_ok=True)
    try:
        files = a.files or make_files(a.crease, d)
        ply, vtp, stl = files[:3]
        info = json.loads(subprocess.run([a.crease, "info", ply, "--json"], check=True,
                                         capture_output=True).stdout)
        nv, nt = info["vertices"], info["triangles"]
        print(f"reference {ply}: {nv} vertices, {nt} triangles")

        mesh = read_xml(vtp)
        check("vtp mesh points", mesh.GetNumberOfPoints(), nv)
        check("vtp mesh triangles", mesh.GetNumberOfPolys(), nt)
        cells = mesh.GetPolys()
        sizes = {cells.GetCellSize(i) for i in range(cells.GetNumberOfCells())}
        check("vtp mesh cell sizes", sizes or {3}, {3})
        sharp = mesh.GetPointData().GetArray("sharp")
        if sharp is None:
            FAILED.append("vtp mesh has no 'sharp' point data")
        else:
            v = vtk_to_numpy(sharp)
            got = {"smooth": int((v == 0).sum()), "edge": int((v == 1).sum()),
                   "corner": int((v == 2).sum())}
            want = {k: info["sharp"][k] for k in got} if info.get("sharp") else got
            check("vtp mesh sharp classes", got, want)
        ref = vtk.vtkPLYReader()
        ref.SetFileName(ply)
        ref.Update()
        pa = vtk_to_numpy(mesh.GetPoints().GetData())
        pb = vtk_to_numpy(ref.GetOutput().GetPoints().GetData())
        check("vtp mesh coordinates equal the PLY's", bool((pa == pb).all()), True)
        conn = vtk_to_numpy(ref.GetOutput().GetPolys().GetConnectivityArray())
        vconn = vtk_to_numpy(mesh.GetPolys().GetConnectivityArray())
        check("vtp mesh triangles equal the PLY's", bool((vconn == conn).all()), True)

        # Without merging, vtkSTLReader keeps every triangle and its three
        # points in file order (with merging it would also drop triangles whose
        # corners coincide, which a PLY may hold).
        r = vtk.vtkSTLReader()
        r.SetFileName(stl)
        r.MergingOff()
        r.Update()
        s = r.GetOutput()
        check("stl triangles", s.GetNumberOfPolys(), nt)
        corners = vtk_to_numpy(s.GetPoints().GetData())
        same = corners.shape == (3 * nt, 3) and bool((corners == pb[conn]).all())
        check("stl triangle corners equal the PLY's triangles", same, True)
        if hasattr(r, "GetHeader"):
            check("stl header names the solid", r.GetHeader().strip().startswith("crease: "), True)

        if len(files) >= 5:
            edges, report = files[3], files[4]
            g = json.load(open(report))["sharp_graph"]
            e = read_xml(edges)
            check("vtp edges points", e.GetNumberOfPoints(), g["vertices"])
            check("vtp edges lines", e.GetNumberOfLines(), g["edges"])
            deg = e.GetPointData().GetArray("degree")
            if deg is None:
                FAILED.append("vtp edges have no 'degree' point data")
            else:
                v = vtk_to_numpy(deg)
                got = {"1": int((v == 1).sum()), "2": int((v == 2).sum()),
                       "3": int((v == 3).sum()), "gt3": int((v > 3).sum())}
                check("vtp edges degree counts", got, g["degree"])
    finally:
        if not a.keep:
            shutil.rmtree(d, ignore_errors=True)
    if FAILED:
        print("FAILED: " + "; ".join(FAILED))
        sys.exit(1)
    print("OK")


if __name__ == "__main__":
    main()
