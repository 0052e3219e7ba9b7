"""The Python package against the command line, scikit-image and bad input.

The `crease` binary is $CREASE_BIN (tests/python.rs sets it to the one cargo
built), else `crease` on PATH.
"""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import crease
from crease_cli import cli


def read_ply(path):
    """crease's binary PLY: (vertices (N, 3) float32, faces (M, 3), sharp (N,))."""
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode()
    n = int(header.split("element vertex ")[1].split()[0])
    m = int(header.split("element face ")[1].split()[0])
    vdt = np.dtype([("p", "<f4", 3), ("sharp", "u1")])
    fdt = np.dtype([("n", "u1"), ("v", "<i4", 3)])
    v = np.frombuffer(data, vdt, n, end)
    f = np.frombuffer(data, fdt, m, end + n * vdt.itemsize)
    assert (f["n"] == 3).all()
    return v["p"], f["v"], v["sharp"]


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    """A rotated, blurred, noisy box (u16, spacing 1, 1, 1.5) as raw and NRRD,
    its (Z, Y, X) array and an isovalue."""
    d = tmp_path_factory.mktemp("scan")
    dims = (40, 36, 30)
    common = ["--dims", ",".join(map(str, dims)), "--spacing", "1,1,1.5",
              "--rotate", "20,30,10", "--noise", "300"]
    cli("synth", "box", *common, "-o", d / "box.raw")
    cli("synth", "box", *common, "-o", d / "box.nhdr")
    array = np.fromfile(d / "box.raw", dtype="<u2").reshape(dims[::-1])
    return {"dir": d, "raw": d / "box.raw", "nhdr": d / "box.nhdr", "array": array,
            "dims": dims, "iso": 15500.0}


@pytest.fixture(scope="module")
def cli_mesh(scan):
    out = scan["dir"] / "cli.ply"
    cli("extract", scan["nhdr"], "-o", out, "--iso", scan["iso"], "--threads", 2, "-q")
    return read_ply(out)


def assert_same_mesh(mesh, ref):
    v, f, s = ref
    assert len(f) > 1000
    np.testing.assert_array_equal(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, f)
    np.testing.assert_array_equal(mesh.sharp, s)


def test_array_gives_the_clis_triangles(scan, cli_mesh):
    mesh = crease.extract(scan["array"], scan["iso"], spacing=(1.5, 1, 1))
    assert_same_mesh(mesh, cli_mesh)
    assert mesh.report["input"]["copied"] is None
    assert mesh.report["isovalue"] == scan["iso"]
    assert mesh.report["mesh"]["triangles"] == len(mesh.faces)


def test_every_layout_of_the_array_gives_the_same_triangles(scan, cli_mesh):
    a = scan["array"]
    fortran = np.asfortranarray(a)
    assert not fortran.flags.c_contiguous
    # A view with steps and a reversed axis over a larger buffer, flipped back.
    big = np.zeros((a.shape[0], a.shape[1], 2 * a.shape[2]), a.dtype)
    big[:, :, ::2] = a[:, :, ::-1]
    strided = big[:, :, ::2][:, :, ::-1]
    assert np.shares_memory(strided, big)
    for view in (fortran, strided, a.astype(np.int64), a.astype(np.float32)):
        mesh = crease.extract(view, scan["iso"], spacing=(1.5, 1, 1))
        assert_same_mesh(mesh, cli_mesh)
        assert mesh.report["input"]["copied"] is None


def test_file_streaming_gives_the_clis_triangles_and_writes_out(scan, cli_mesh, tmp_path):
    mesh = crease.extract_file(scan["nhdr"], scan["iso"])
    assert_same_mesh(mesh, cli_mesh)
    raw = crease.extract_file(scan["raw"], scan["iso"], dims=scan["dims"], dtype="uint16",
                              spacing=(1, 1, 1.5))
    assert_same_mesh(raw, cli_mesh)
    out = tmp_path / "m.ply"
    report = crease.extract_file(scan["nhdr"], scan["iso"], out=out, threads=1)
    assert isinstance(report, dict) and report["output"] == str(out)
    assert open(out, "rb").read() == open(scan["dir"] / "cli.ply", "rb").read()


def test_iso50_is_the_clis(scan):
    info = json.loads(cli("info", scan["nhdr"], "--json").stdout)
    mesh = crease.extract(scan["array"], spacing=(1.5, 1, 1))
    assert mesh.report["isovalue"] == pytest.approx(info["iso50"], rel=1e-6)


def test_one_and_two_threads_give_identical_meshes(scan):
    a = crease.extract(scan["array"], scan["iso"], threads=1)
    b = crease.extract(scan["array"], scan["iso"], threads=2)
    for x, y in ((a.vertices, b.vertices), (a.faces, b.faces), (a.sharp, b.sharp)):
        assert x.tobytes() == y.tobytes()
    assert a.sharp_edges().tobytes() == b.sharp_edges().tobytes()


def test_save_and_sharp_edges_match_the_cli(scan, tmp_path):
    mesh = crease.extract(scan["array"], scan["iso"], spacing=(1.5, 1, 1))
    edges_ply = tmp_path / "edges.ply"
    cli("extract", scan["nhdr"], "-o", tmp_path / "cli.ply", "--iso", scan["iso"], "-q",
        "--edges", edges_ply)
    # The CLI's edge PLY holds the graph's vertices and edges; compare positions.
    data = open(edges_ply, "rb").read()
    header = data[: data.index(b"end_header\n")].decode()
    n_edges = int(header.split("element edge ")[1].split()[0])
    edges = mesh.sharp_edges()
    assert edges.shape == (n_edges, 2) and n_edges > 20
    assert (edges[:, 0] < edges[:, 1]).all()
    assert (mesh.sharp[edges] > 0).all()  # SELECTIVEFINDSHARP: both ends sharp
    assert len(mesh.sharp_edges(selective=False)) >= n_edges
    for ext in ("ply", "vtp", "stl", "off", "obj"):
        mesh.save(tmp_path / f"m.{ext}")
        assert (tmp_path / f"m.{ext}").stat().st_size > 0
    assert read_ply(tmp_path / "m.ply")[1].tobytes() == mesh.faces.astype("<i4").tobytes()
    with pytest.raises(ValueError, match="unknown mesh format"):
        mesh.save(tmp_path / "m.xyz")
    with pytest.raises(OSError):
        mesh.save(tmp_path / "no" / "such" / "dir" / "m.ply")


def test_to_trimesh_is_a_closed_outward_mesh_with_the_classes(capsys):
    """A box of 1000s: trimesh sees it watertight, consistently wound, with
    positive volume (faces point outward) equal to the box's, and the sharp
    classes as a vertex attribute. progress=True draws one line per stage."""
    a = np.zeros((20, 20, 20), np.uint16)
    a[5:15, 6:14, 4:16] = 1000  # 10 × 8 × 12 samples: a 10 × 8 × 12 box at ISO50
    mesh = crease.extract(a, progress=True)
    err = capsys.readouterr().err
    assert "crease: slices 20/20\n" in err and "crease: write" in err
    t = mesh.to_trimesh()
    assert t.is_watertight and t.is_winding_consistent
    assert t.volume == pytest.approx(10 * 8 * 12, rel=1e-6)
    assert len(t.vertices) == len(mesh.vertices)
    np.testing.assert_array_equal(t.vertex_attributes["sharp"], mesh.sharp)
    assert (mesh.sharp == 2).sum() == 8


def test_to_pyvista_builds_polydata_cells(monkeypatch):
    """to_pyvista's contract with PyVista: points, a flat [3, a, b, c, ...]
    face array, sharp as point data. PyVista itself (with VTK, 100 MB) is not
    in the test venv, so a stand-in module records what it is given."""
    import types

    class PolyData:
        def __init__(self, points, faces):
            self.points, self.faces, self.point_data = points, faces, {}

    monkeypatch.setitem(sys.modules, "pyvista", types.SimpleNamespace(PolyData=PolyData))
    mesh = crease.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [1, 0, 3]],
                       [1, 1, 0, 2])
    p = mesh.to_pyvista()
    np.testing.assert_array_equal(p.points, mesh.vertices)
    assert p.faces.tolist() == [3, 0, 1, 2, 3, 1, 0, 3]
    np.testing.assert_array_equal(p.point_data["sharp"], [1, 1, 0, 2])


def test_meshes_made_by_hand_are_checked():
    m = crease.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], [[0, 1, 2], [1, 0, 3]],
                    [1, 1, 0, 0])
    assert m.sharp_edges().tolist() == [[0, 1]]  # the right-angle fold, both ends sharp
    assert m.sharp_edges(angle=100).tolist() == [[0, 1]]
    assert m.sharp_edges(angle=80).tolist() == []
    with pytest.raises(ValueError, match="angle"):
        m.sharp_edges(angle=0)
    with pytest.raises(ValueError, match="vertices must be"):
        crease.Mesh(np.zeros((3, 2)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="one class per vertex"):
        crease.Mesh(np.zeros((3, 3)), [[0, 1, 2]], [0, 0])
    with pytest.raises(ValueError, match="uses vertex 7"):
        crease.Mesh(np.zeros((3, 3)), [[0, 1, 7]]).sharp_edges()


def test_memmap_is_read_in_place(tmp_path):
    """Private (anonymous) memory stays far below the array's size while a
    memmap is meshed: it is read in place, not copied. Sampled in the
    progress callback, in a fresh process; a deliberate copy shows the probe
    sees copies."""
    path = tmp_path / "big.raw"
    shape = (256, 256, 256)  # (Z, Y, X) float32: 64 MiB
    z, y, x = np.ogrid[: shape[0], : shape[1], : shape[2]]
    vol = np.memmap(path, dtype=np.float32, mode="w+", shape=shape)
    for k in range(shape[0]):
        vol[k] = 60.0 - np.sqrt((x - 128.0) ** 2 + (y - 128.0) ** 2 + (k - 128.0) ** 2)
    vol.flush()
    del vol
    script = textwrap.dedent(
        f"""
        import numpy as np, crease, json
        def anon():
            for line in open("/proc/self/status"):
                if line.startswith("RssAnon:"):
                    return int(line.split()[1]) * 1024
        peak = [anon()]
        def probe(stage, done, total):
            peak[0] = max(peak[0], anon())
        vol = np.memmap({str(path)!r}, dtype=np.float32, mode="r", shape={shape!r})
        base = anon()
        mesh = crease.extract(vol, 0.0, threads=2, progress=probe)
        during = peak[0] - base
        copy = np.array(vol)
        after_copy = anon() - base
        print(json.dumps({{"during": during, "copy": after_copy, "faces": len(mesh.faces),
                          "copied": mesh.report["input"]["copied"]}}))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    size = 4 * np.prod(shape)
    assert r["copied"] is None
    assert r["faces"] > 10000
    assert r["copy"] > 0.9 * size, r  # the probe sees a copy when there is one
    assert r["during"] < 0.5 * size, r


def test_bad_arrays_raise_clear_value_errors():
    with pytest.raises(ValueError, match="3-D array shaped"):
        crease.extract(np.zeros((8, 8)), 0.5)
    with pytest.raises(ValueError, match="at least 2 samples"):
        crease.extract(np.zeros((0, 8, 8)), 0.5)
    with pytest.raises(ValueError, match="at least 2 samples"):
        crease.extract(np.zeros((1, 8, 8)), 0.5)
    nan = np.zeros((6, 7, 8))
    nan[2, 3, 4] = np.nan
    with pytest.raises(ValueError, match=r"numpy index \[2, 3, 4\]\) is NaN"):
        crease.extract(nan, 0.5)
    with pytest.raises(ValueError, match="dtype object"):
        crease.extract(np.empty((4, 4, 4), dtype=object), 0.5)
    with pytest.raises(ValueError, match="dtype complex128"):
        crease.extract(np.zeros((4, 4, 4), complex), 0.5)
    ok = np.zeros((6, 6, 6), np.float32)
    with pytest.raises(ValueError, match="level must be a finite number"):
        crease.extract(ok, float("nan"))
    with pytest.raises(ValueError, match="spacing"):
        crease.extract(ok, 0.5, spacing=(1, -1, 1))
    with pytest.raises(ValueError, match="method must be"):
        crease.extract(ok, 0.5, method="flying-edges")
    with pytest.raises(ValueError, match="gradient must be"):
        crease.extract(ok, 0.5, gradient="sobel")
    with pytest.raises(ValueError, match="threads"):
        crease.extract(ok, 0.5, threads=-1)
    with pytest.raises(ValueError, match="no two peaks"):
        crease.extract(ok)  # constant: no ISO50


def test_files_raise_os_errors_with_the_clis_messages(tmp_path):
    with pytest.raises(FileNotFoundError, match="file not found"):
        crease.extract_file(tmp_path / "missing.nrrd", 1.0)
    bad = tmp_path / "bad.nhdr"
    bad.write_text("NRRD0004\ntype: ushort\ndimension: 3\nsizes: 4 4\n")
    with pytest.raises(OSError):
        crease.extract_file(bad, 1.0)
    raw = tmp_path / "v.raw"
    raw.write_bytes(bytes(100))
    with pytest.raises(ValueError, match="--dims"):
        crease.extract_file(raw, 1.0)  # a raw file needs dims and dtype


def test_copies_are_made_and_named_only_where_needed():
    a = np.zeros((8, 8, 8), np.float16)
    a[2:6, 2:6, 2:6] = 1
    m = crease.extract(a, 0.5)
    assert "float16" in m.report["input"]["copied"]
    b = crease.extract(a.astype(">f4"), 0.5)
    assert "byte order" in b.report["input"]["copied"]
    assert b.faces.tobytes() == m.faces.tobytes()
    c = crease.extract(a.astype(bool), 0.5)
    assert c.report["input"]["copied"] is None
    assert c.faces.tobytes() == m.faces.tobytes()


def test_a_progress_callable_sees_every_stage_and_its_exception_stops_the_run(scan):
    seen, calls = {}, {}

    def record(stage, done, total):
        seen[stage] = (done, total)
        calls[stage] = calls.get(stage, 0) + 1

    crease.extract(scan["array"], progress=record)
    nz = scan["array"].shape[0]
    assert seen["histogram"] == (nz, nz) and seen["slices"] == (nz, nz)
    assert calls["histogram"] == nz and calls["slices"] == nz  # one ISO50 pass
    assert seen["write"][0] == seen["write"][1] > 0

    class Stop(Exception):
        pass

    def stop(stage, done, total):
        if stage == "slices" and done == 3:
            raise Stop()

    with pytest.raises(Stop):
        crease.extract(scan["array"], scan["iso"], progress=stop)


def test_ctrl_c_interrupts_cleanly(tmp_path):
    """SIGINT during a run raises KeyboardInterrupt promptly in the caller."""
    script = textwrap.dedent(
        """
        import os, signal, threading, time, numpy as np, crease
        # A test run started in the background inherits SIGINT ignored, and
        # Python then installs no handler: install the usual one.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        vol = np.random.default_rng(1).random((160, 160, 160), dtype=np.float32)
        threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        t = time.monotonic()
        try:
            crease.extract(vol, 0.5, threads=1)
            print("finished")
        except KeyboardInterrupt:
            print("interrupted", round(time.monotonic() - t, 2))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("interrupted"), out.stdout


def _surface_samples(verts, faces, n=6):
    """Points spread over every triangle (barycentric grid of n per side)."""
    w = [(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)]
    w = np.array(w, np.float64) / n
    tri = verts[faces].astype(np.float64)  # (M, 3, 3)
    return np.einsum("wk,mkd->mwd", w, tri).reshape(-1, 3)


def _distances(points, verts, faces):
    from scipy.spatial import cKDTree

    d, _ = cKDTree(_surface_samples(verts, faces)).query(points)
    return d


@pytest.mark.parametrize("shape", ["sphere", "box"])
def test_same_surface_as_skimage_marching_cubes(shape):
    """crease and skimage.measure.marching_cubes on the same (Z, Y, X) array
    and spacing (skimage's vertices, in (z, y, x), reversed) give the same
    surface: skimage's vertices lie within half a voxel of crease's surface
    and crease's smooth vertices within half a voxel of skimage's, a tenth of
    a voxel on average. crease's sharp vertices may lie farther: marching
    cubes cuts the box's edges and corners, which crease keeps (up to a voxel).
    The volume is a CT-like erf profile (σ 0.8 voxel) of a signed distance."""
    from scipy.special import erfc
    from skimage.measure import marching_cubes

    spacing = (1.5, 1.0, 1.0)  # (dz, dy, dx)
    n = (36, 52, 56)
    zz, yy, xx = np.meshgrid(
        *(np.arange(k) * s for k, s in zip(n, spacing)), indexing="ij"
    )
    c = [(k - 1) / 2 * s for k, s in zip(n, spacing)]
    if shape == "sphere":
        sdf = np.sqrt((zz - c[0]) ** 2 + (yy - c[1]) ** 2 + (xx - c[2]) ** 2) - 20.0
    else:
        sdf = np.maximum.reduce(
            [np.abs(zz - c[0]) - 15.0, np.abs(yy - c[1]) - 12.0, np.abs(xx - c[2]) - 17.0]
        )
    vol = (1000 * 0.5 * erfc(sdf / (0.8 * np.sqrt(2)))).astype(np.float32)
    mesh = crease.extract(vol, 500.0, spacing=spacing)
    verts, faces, _, _ = marching_cubes(vol, 500.0, spacing=spacing)
    verts = np.ascontiguousarray(verts[:, ::-1])  # (z, y, x) -> (x, y, z)
    voxel = min(spacing)
    a = _distances(mesh.vertices, verts, faces) / voxel
    b = _distances(verts, mesh.vertices, mesh.faces) / voxel
    smooth = mesh.sharp == 0
    assert b.max() < 0.5 and a[smooth].max() < 0.5, (b.max(), a[smooth].max())
    assert a.max() < 1.0, a.max()
    assert a.mean() < 0.15 and b.mean() < 0.15, (a.mean(), b.mean())
    if shape == "box":
        assert (mesh.sharp == 2).sum() == 8
    else:
        assert not mesh.sharp.any()
