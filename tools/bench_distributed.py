#!/usr/bin/env python3
"""crease.distributed on a LocalCluster against `crease extract`, same run
(issue 18); not run in CI.

On the 512^3 u16 stepped block of tools/bench.sh (45x45 pose, spacing
1,1,1.5, noise +-300, iso 15500), in the page cache: `crease extract
--threads 2` as a whole process, and `crease.distributed.extract` on a
LocalCluster of 2 worker processes x 1 thread (started once, not timed;
threads=1 per task, default split: two parts per worker), wall seconds,
median of RUNS (default 3), and their ratio (target <= 1.3x). The meshes
are checked to be the same bytes.

Then, from the distributed run with the median wall: per-slab pass-1
seconds, the selection's seconds, the gather (bytes of the part files the
stitch reads), the stitch's seconds, and a scaling model projected to W
workers (default 64) on a V-voxel scan (default 400 G voxels): pass 1
parallel over the workers, limited by the shared storage's read bandwidth;
the selection and the stitch serial.

Usage: PY=target/pytest-venv/bin/python; $PY tools/bench_distributed.py [RUNS]
  (the venv `cargo test --release --test python` builds, with the wheel)
  BIN=FILE       the crease binary (default target/release/crease)
  VOLDIR=DIR     keep the volume there between runs (default: a temp dir)
  WORKERS=64 VOXELS=400e9 BANDWIDTH=10e9 (bytes/s of the shared storage)
"""

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import crease.distributed
import distributed

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.environ.get("BIN") or os.path.join(ROOT, "target", "release", "crease")
ISO = 15500.0
DIMS = (512, 512, 512)


def block(vd):
    vol = os.path.join(vd, "block.nhdr")
    if not os.path.exists(vol):
        subprocess.run([BIN, "synth", "block", "--dims", ",".join(map(str, DIMS)),
                        "--spacing", "1,1,1.5", "--rotate", "45,45,0", "--noise", "300",
                        "-o", vol], check=True, capture_output=True)
    for f in (vol, os.path.join(vd, "block.raw")):  # into the page cache
        with open(f, "rb") as fh:
            while fh.read(1 << 24):
                pass
    return vol


def timed_extract(vol, out):
    t0 = time.perf_counter()
    subprocess.run([BIN, "extract", vol, "--iso", str(ISO), "--threads", "2", "--quiet",
                    "-o", out], check=True)
    return time.perf_counter() - t0


def timed_distributed(client, vol, out, work):
    t0 = time.perf_counter()
    report = crease.distributed.extract(vol, ISO, out, client=client, threads=1,
                                        workdir=work, keep=True)
    wall = time.perf_counter() - t0
    parts = sorted(f for f in os.listdir(work) if f.startswith("part-"))
    report["gather_bytes"] = sum(os.path.getsize(os.path.join(work, f)) for f in parts)
    shutil.rmtree(work)
    return wall, report


def model(report, workers, voxels, bandwidth):
    """The run's times projected to `workers` workers on a `voxels`-voxel scan
    of the same kind of object, scaled up (sharp features are curves, the
    surface an area)."""
    n = DIMS[0] * DIMS[1] * DIMS[2]
    scale = (voxels / n) ** (1 / 3)  # linear size
    t = report["tasks"]
    slab_cpu = sum(s["seconds"] for s in t["slab"])
    pass1_compute = slab_cpu * scale**3 / workers
    pass1_read = voxels * 2 / bandwidth  # u16 samples read once over the storage
    select = t["select"]["seconds"] * scale  # candidates ~ feature length
    gather = report["gather_bytes"] * scale**2  # records ~ surface area
    stitch_rate = report["gather_bytes"] / t["stitch"]["seconds"]
    stitch = t["stitch"]["seconds"] * scale**2
    stitch_read = gather / bandwidth
    pass1 = max(pass1_compute, pass1_read)
    total = pass1 + select + max(stitch, stitch_read)
    return {
        "scale": scale, "slab_cpu": slab_cpu, "pass1_compute": pass1_compute,
        "pass1_read": pass1_read, "pass1": pass1, "select": select, "gather": gather,
        "stitch_rate": stitch_rate, "stitch": stitch, "stitch_read": stitch_read,
        "total": total,
    }


def main():
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    workers = int(float(os.environ.get("WORKERS", "64")))
    voxels = float(os.environ.get("VOXELS", "400e9"))
    bandwidth = float(os.environ.get("BANDWIDTH", "10e9"))
    tmp = tempfile.mkdtemp(prefix="crease-bench-dist.")
    vd = os.environ.get("VOLDIR") or tmp
    os.makedirs(vd, exist_ok=True)
    try:
        vol = block(vd)
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster, \
                distributed.Client(cluster) as client:
            walls_x, walls_d, reports = [], [], []
            for r in range(runs):  # interleaved, so both see the same machine load
                want = os.path.join(tmp, "extract.ply")
                got = os.path.join(tmp, "dask.ply")
                walls_x.append(timed_extract(vol, want))
                wall, report = timed_distributed(client, vol, got, os.path.join(tmp, "work"))
                walls_d.append(wall)
                reports.append(report)
                with open(want, "rb") as a, open(got, "rb") as b:
                    if a.read() != b.read():
                        sys.exit("the meshes differ: crease.distributed is not crease extract")
        x, d = statistics.median(walls_x), statistics.median(walls_d)
        report = reports[walls_d.index(sorted(walls_d)[len(walls_d) // 2])]
        print(f"crease extract --threads 2 s: {' '.join(f'{w:.2f}' for w in walls_x)}",
              file=sys.stderr)
        print(f"crease.distributed 2x1 s:     {' '.join(f'{w:.2f}' for w in walls_d)}",
              file=sys.stderr)
        print(f"512^3 u16 block, median of {runs}: crease extract --threads 2 {x:.2f} s, "
              f"crease.distributed on 2 workers x 1 thread {d:.2f} s, ratio {d / x:.2f}x "
              f"(target <= 1.3x)")
        t = report["tasks"]
        print(f"parts {report['parts']}; plan {t['plan']['seconds']:.2f} s; pass 1 per slab s: "
              + " ".join(f"{s['seconds']:.2f}" for s in t["slab"])
              + f"; select {t['select']['seconds']:.3f} s; gather "
              f"{report['gather_bytes'] / 2**20:.1f} MiB; stitch {t['stitch']['seconds']:.2f} s")
        m = model(report, workers, voxels, bandwidth)
        print(f"model, {workers} workers on {voxels / 1e9:.0f} G voxels (x{m['scale']:.1f} "
              f"linear, same object scaled; storage {bandwidth / 1e9:.0f} GB/s):")
        print(f"  pass 1 {m['pass1']:.0f} s = max(compute {m['slab_cpu']:.2f} s x "
              f"{m['scale']:.1f}^3 / {workers} = {m['pass1_compute']:.0f} s, "
              f"read {voxels * 2 / 1e9:.0f} GB = {m['pass1_read']:.0f} s)")
        print(f"  select {m['select']:.1f} s (serial, ~ feature length)")
        print(f"  gather {m['gather'] / 1e9:.1f} GB of parts; stitch {m['stitch']:.0f} s "
              f"(serial at {m['stitch_rate'] / 2**20:.1f} MiB/s of parts, ~ surface area; "
              f"reading them {m['stitch_read']:.1f} s)")
        print(f"  total ~ {m['total']:.0f} s; serial share (select + stitch) "
              f"{(m['select'] + m['stitch']) / m['total']:.0%}")
        print(json.dumps({"extract_s": walls_x, "distributed_s": walls_d, "tasks": t,
                          "gather_bytes": report["gather_bytes"], "model": m}),
              file=sys.stderr)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
