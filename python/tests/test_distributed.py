"""crease.distributed.extract on a real dask.distributed LocalCluster of two
worker processes: the mesh file is byte for byte `crease extract`'s, also
when a worker is killed (SIGKILL) in the middle of pass 1 or of the stitch;
each worker's peak memory is bounded by its slab, not the volume; a bad
input raises and leaves nothing behind; progress=True shows Dask's bar.

The `crease` binary is $CREASE_BIN (tests/python.rs sets it), else `crease`
on PATH.
"""

import gzip
import json
import os
import re

import pytest

distributed = pytest.importorskip("distributed")

import crease  # noqa: E402
import crease.distributed  # noqa: E402
from crease_cli import cli  # noqa: E402

MIB = 1 << 20


def local_cluster():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    dashboard_address=None)


@pytest.fixture(scope="module")
def client():
    with local_cluster() as cluster:
        with distributed.Client(cluster) as c:
            yield c


def everything_under(path):
    """Every file and folder under `path`, relative, sorted."""
    found = []
    for root, dirs, files in os.walk(path):
        for n in dirs + files:
            found.append(os.path.relpath(os.path.join(root, n), path))
    return sorted(found)


VOLUMES = {
    # Corners and horizontal edges on the seams of 3 parts (z = 10, 20).
    "seams": ["box", "--dims", "24,24,31", "--size", "12,14,10", "--center", "11.5,12,15"],
    "noisy": ["block", "--dims", "40,40,32", "--spacing", "1,1,1.5", "--rotate", "45,45,0",
              "--noise", "300"],
    # Taller than the volume: the surface leaves it at z = 0 and at the top.
    "open": ["prism", "--dims", "28,28,24", "--size", "16,16,60", "--rotate", "0,0,20"],
}


def volume_and_want(tmp_path, name):
    """The volume `name` and the mesh `crease extract` makes of it."""
    vol = tmp_path / f"{name}.nhdr"
    cli("synth", *VOLUMES[name], "-o", vol)
    want = tmp_path / "extract.ply"
    cli("extract", vol, "--iso", "15500", "-o", want, "--quiet")
    return vol, want


@pytest.mark.parametrize("name", sorted(VOLUMES))
@pytest.mark.parametrize("slab_slices", [10, 7])
def test_a_local_cluster_writes_the_bytes_of_crease_extract(client, tmp_path, name, slab_slices):
    vol, want = volume_and_want(tmp_path, name)
    got = tmp_path / "dask.ply"
    report = crease.distributed.extract(vol, 15500.0, got, client=client,
                                        slab_slices=slab_slices)
    assert got.read_bytes() == want.read_bytes()
    assert report["parts"] >= 2
    slabs = report["tasks"]["slab"]
    assert len(slabs) == report["parts"]
    assert all(s["seconds"] > 0 for s in slabs)
    assert sum(s["part_bytes"] for s in slabs) > 0
    assert report["tasks"]["stitch"]["seconds"] > 0
    assert report["mesh"]["triangles"] > 0
    # Nothing left beside the mesh: the work directory is gone.
    assert everything_under(tmp_path) == sorted(
        [f"{name}.nhdr", f"{name}.raw", "extract.ply", "dask.ply"])


def zarr_v2(raw, dims, path, chunk_z):
    """The u16 little-endian samples `raw` of `dims` (x, y, z) as a Zarr v2
    array at `path`, uncompressed, chunks of `chunk_z` slices (shape (Z, Y, X))."""
    nx, ny, nz = dims
    os.makedirs(path)
    meta = {"zarr_format": 2, "shape": [nz, ny, nx], "chunks": [chunk_z, ny, nx],
            "dtype": "<u2", "compressor": None, "fill_value": 0, "order": "C",
            "filters": None}
    with open(os.path.join(path, ".zarray"), "w") as f:
        json.dump(meta, f)
    plane = nx * ny * 2
    for c in range(0, nz, chunk_z):
        chunk = raw[c * plane:(c + chunk_z) * plane]
        chunk += bytes(chunk_z * plane - len(chunk))  # the last chunk, padded
        with open(os.path.join(path, f"{c // chunk_z}.0.0"), "wb") as f:
            f.write(chunk)


def test_a_zarr_array_read_per_slab_gives_the_same_bytes(client, tmp_path):
    vol, _ = volume_and_want(tmp_path, "noisy")
    header = vol.read_text()
    assert "type: uint16" in header or "type: unsigned short" in header, header
    assert re.search(r"(?m)^endian: little", header), header
    zarr = tmp_path / "noisy.zarr"
    zarr_v2((tmp_path / "noisy.raw").read_bytes(), (40, 40, 32), zarr, chunk_z=5)
    got = tmp_path / "dask.ply"
    # The Zarr array has no spacing: the NRRD's 1,1,1.5 differ, so compare
    # with crease extract of the array itself, and its chunks cut the parts.
    want = tmp_path / "zarr-extract.ply"
    cli("extract", zarr, "--iso", "15500", "-o", want, "--quiet")
    crease.distributed.extract(zarr, 15500.0, got, client=client, slab_slices=7)
    assert got.read_bytes() == want.read_bytes()


def worker_pids(client):
    return set(client.run(os.getpid).values())


@pytest.mark.parametrize("given_workdir", [False, True])
@pytest.mark.parametrize("victim", ["slab:1", "stitch"])
def test_a_worker_killed_mid_task_is_survived_with_the_same_bytes(
        client, tmp_path, monkeypatch, victim, given_workdir):
    vol, want = volume_and_want(tmp_path, "noisy")
    marker = tmp_path / "killed"
    monkeypatch.setenv(crease.distributed.KILL_ENV, f"{victim}@{marker}")
    pids = worker_pids(client)
    work = tmp_path / "work" if given_workdir else None
    got = tmp_path / "dask.ply"
    crease.distributed.extract(vol, 15500.0, got, client=client, slab_slices=8, workdir=work)
    # The hook did kill a worker of the cluster, mid-task, its temp file there.
    said = marker.read_text()
    m = re.match(rf"{victim.split(':')[0]} -?\d+ killed pid (\d+) at (slices|write) (\d+)/(\d+)",
                 said)
    assert m, said
    killed, stage, done, total = int(m[1]), m[2], int(m[3]), int(m[4])
    assert killed in pids
    assert 0 < done < total if stage == "slices" else done > 0
    distributed_wait_for_workers(client, 2)
    assert killed not in worker_pids(client)
    # Dask ran the task again, and the mesh is the same bytes.
    assert got.read_bytes() == want.read_bytes()
    # No orphaned temporary file, part or selection: the killed task's
    # `*.tmp.*` file is gone with the rest.
    expected = ["dask.ply", "extract.ply", "killed", "noisy.nhdr", "noisy.raw"]
    if given_workdir:
        expected += ["work", os.path.join("work", "plan.json")]
    assert everything_under(tmp_path) == sorted(expected)


def distributed_wait_for_workers(client, n):
    client.wait_for_workers(n, timeout=60)


def test_the_kill_hook_is_checked(client, tmp_path, monkeypatch):
    vol, _ = volume_and_want(tmp_path, "seams")
    monkeypatch.setenv(crease.distributed.KILL_ENV, "pass2")
    with pytest.raises(ValueError, match=crease.distributed.KILL_ENV):
        crease.distributed.extract(vol, 15500.0, tmp_path / "m.ply", client=client)


def vm_kib(field):
    with open("/proc/self/status") as f:
        return int(re.search(rf"^{field}:\s+(\d+) kB", f.read(), re.M).group(1))


def reset_peak_and_rss():
    """In a worker: resets its peak RSS, returns its RSS in bytes."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    return vm_kib("VmRSS") * 1024


def peak_rss():
    return vm_kib("VmHWM") * 1024


def test_each_worker_peak_memory_is_bounded_by_its_slab(tmp_path):
    # 512 x 512 x 384 u16: 192 MiB of samples, 384 MiB as the f32 pass 1
    # computes in. A slab task holds pass 1's sliding windows (a few slices,
    # whatever its depth: `memory.windows_bytes` of the run's report, 42 MiB
    # here), the input's memory-mapped window (16 MiB) and a part's buffers;
    # the bound is the windows, the map and 24 MiB, well below a
    # whole-volume load.
    nx, ny, nz = 512, 512, 384
    vol = tmp_path / "big.nhdr"
    cli("synth", "block", "--dims", f"{nx},{ny},{nz}", "--rotate", "45,45,0", "-o", vol)
    want = tmp_path / "extract.ply"
    cli("extract", vol, "--iso", "15500", "-o", want, "--quiet", "--threads", "2",
        "--report", tmp_path / "report.json")
    windows = json.loads((tmp_path / "report.json").read_text())["memory"]["windows_bytes"]
    samples = nx * ny * nz * 2
    bound = windows + 16 * MIB + 24 * MIB
    assert bound < samples / 2, (windows, samples)
    with local_cluster() as cluster, distributed.Client(cluster) as c:
        # Fresh workers: their resident set now is the baseline.
        before = c.run(reset_peak_and_rss)
        pids = c.run(os.getpid)
        report = crease.distributed.extract(vol, 15500.0, tmp_path / "dask.ply", client=c,
                                            slab_slices=48)
        after = c.run(peak_rss)
    assert report["parts"] == 8
    tasks = report["tasks"]["slab"] + [report["tasks"]["select"], report["tasks"]["stitch"]]
    # Each task's own peak above its start, as the report gives it.
    for t in tasks:
        assert t["rss_peak"] is not None and t["rss_peak"] - t["rss_start"] < bound, t
    # Each worker's peak over the run (a task resets the peak as it starts:
    # the largest of its tasks' peaks and the one since) above its baseline.
    assert set(pids.values()) == {t["pid"] for t in report["tasks"]["slab"]}
    for w, pid in pids.items():
        peak = max([after[w]] + [t["rss_peak"] for t in tasks if t["pid"] == pid])
        grown = peak - before[w]
        assert grown < bound, f"worker {w} grew {grown / MIB:.0f} MiB (bound {bound / MIB:.0f} MiB)"
    # They did the work: the mesh is the one crease extract writes.
    assert (tmp_path / "dask.ply").read_bytes() == want.read_bytes()


def gzip_volume_cut_short(tmp_path, name):
    """The volume `name` as a gzip NRRD whose stream stops at 60 %: its
    header reads fine; pass 1 of the later parts fails."""
    vol, _ = volume_and_want(tmp_path, name)
    raw = (tmp_path / f"{name}.raw").read_bytes()
    packed = gzip.compress(raw)
    (tmp_path / "cut.raw.gz").write_bytes(packed[: len(packed) * 6 // 10])
    header = vol.read_text()
    header = re.sub(r"(?m)^encoding: .*$", "encoding: gzip", header)
    header = re.sub(r"(?m)^data file: .*$", "data file: cut.raw.gz", header)
    assert "encoding: gzip" in header and "cut.raw.gz" in header
    cut = tmp_path / "cut.nhdr"
    cut.write_text(header)
    return cut


@pytest.mark.parametrize("given_workdir", [False, True])
def test_a_damaged_volume_raises_and_leaves_nothing(client, tmp_path, given_workdir):
    cut = gzip_volume_cut_short(tmp_path, "noisy")
    before = everything_under(tmp_path)
    with pytest.raises(OSError, match=r"cut\.raw\.gz|gzip"):
        crease.distributed.extract(cut, 15500.0, tmp_path / "m.ply", client=client,
                                   slab_slices=6,
                                   workdir=tmp_path / "work" if given_workdir else None)
    # No mesh, no part, no temporary file; a work directory given keeps its plan.
    left = ["work", os.path.join("work", "plan.json")] if given_workdir else []
    assert everything_under(tmp_path) == sorted(before + left)
    # extract_file says the same of it.
    with pytest.raises(OSError, match=r"cut\.raw\.gz|gzip"):
        crease.extract_file(cut, 15500.0, out=tmp_path / "m.ply")


def test_a_missing_input_raises_and_leaves_nothing(client, tmp_path):
    with pytest.raises(OSError):
        crease.distributed.extract(tmp_path / "nope.nhdr", 1.0, tmp_path / "m.ply",
                                   client=client)
    assert list(tmp_path.iterdir()) == []


def test_a_bad_level_raises_and_leaves_nothing(client, tmp_path):
    vol, _ = volume_and_want(tmp_path, "seams")
    before = everything_under(tmp_path)
    with pytest.raises(ValueError, match="level"):
        crease.distributed.extract(vol, float("nan"), tmp_path / "m.ply", client=client)
    assert everything_under(tmp_path) == before


def test_progress_shows_dask_progress_bar(client, tmp_path, capsys):
    vol, want = volume_and_want(tmp_path, "seams")
    got = tmp_path / "dask.ply"
    crease.distributed.extract(vol, 15500.0, got, client=client, slab_slices=10,
                               progress=True)
    shown = capsys.readouterr()
    assert "100% Completed" in shown.out + shown.err
    assert got.read_bytes() == want.read_bytes()
