"""crease.distributed.extract on a real dask.distributed LocalCluster of two
worker processes: the mesh file is byte for byte `crease extract`'s.

The `crease` binary is $CREASE_BIN (tests/python.rs sets it), else `crease`
on PATH. Not covered yet (issue 18): a worker killed mid-task, per-worker
memory, Zarr input.
"""

import os
import shutil
import subprocess

import pytest

distributed = pytest.importorskip("distributed")

import crease.distributed  # noqa: E402

CREASE = os.environ.get("CREASE_BIN") or shutil.which("crease")


def cli(*args):
    if CREASE is None:
        pytest.fail("no crease binary: set CREASE_BIN or put crease on PATH")
    out = subprocess.run([CREASE, *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, f"crease {' '.join(map(str, args))}: {out.stderr}"
    return out


@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as c:
            yield c


VOLUMES = {
    # Corners and horizontal edges on the seams of 3 parts (z = 10, 20).
    "seams": ["box", "--dims", "24,24,31", "--size", "12,14,10", "--center", "11.5,12,15"],
    "noisy": ["block", "--dims", "40,40,32", "--spacing", "1,1,1.5", "--rotate", "45,45,0",
              "--noise", "300"],
    # Taller than the volume: the surface leaves it at z = 0 and at the top.
    "open": ["prism", "--dims", "28,28,24", "--size", "16,16,60", "--rotate", "0,0,20"],
}


@pytest.mark.parametrize("name", sorted(VOLUMES))
@pytest.mark.parametrize("slab_slices", [10, 7])
def test_a_local_cluster_writes_the_bytes_of_crease_extract(client, tmp_path, name, slab_slices):
    vol = tmp_path / f"{name}.nhdr"
    cli("synth", *VOLUMES[name], "-o", vol)
    want = tmp_path / "extract.ply"
    cli("extract", vol, "--iso", "15500", "-o", want, "--quiet")
    got = tmp_path / "dask.ply"
    report = crease.distributed.extract(vol, 15500.0, got, client=client,
                                        slab_slices=slab_slices)
    assert got.read_bytes() == want.read_bytes()
    assert report["parts"] >= 2
    assert len(report["tasks"]["slab"]) == report["parts"]
    assert report["mesh"]["triangles"] > 0
    # Nothing left beside the mesh: the work directory is gone.
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"{name}.nhdr", f"{name}.raw", "extract.ply", "dask.ply"])


def test_a_bad_input_raises_and_leaves_nothing(client, tmp_path):
    with pytest.raises(OSError):
        crease.distributed.extract(tmp_path / "nope.nhdr", 1.0, tmp_path / "m.ply",
                                   client=client)
    assert list(tmp_path.iterdir()) == []
