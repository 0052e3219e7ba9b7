"""crease on ``dask.distributed``: one volume meshed by many workers.

``crease.distributed.extract(source, level, out, client=client)`` runs the
steps of ``crease plan / slab / select / stitch`` (docs/distributed.md) as
Dask tasks on a ``Client`` you made (``LocalCluster``, ``SLURMCluster`` from
dask-jobqueue, ``KubeCluster`` from dask-kubernetes): pass 1 of each slab
part on any worker, then the global selection and the stitch. The mesh file
is byte for byte the one ``crease.extract_file(source, level, out)`` (and
``crease extract``) writes with the same options.

Every task writes its file under a temporary name and renames it when
complete, so Dask's retries after a lost worker give the same file. The work
directory must be on storage every worker sees (by default a folder beside
``out``); it is removed when the mesh is written unless ``keep=True``.

Not there yet (issue 18): Zarr input, per-worker memory assertions, the
benchmark; pass 2 runs in one task (the stitch).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import time
from typing import Any, Dict, Optional

from . import _crease

__all__ = ["extract"]


def _options(gradient: str, method: str, paper: bool, threads: int) -> tuple:
    return (gradient, method, bool(paper), int(threads))


def _timed(f, *args) -> Dict[str, Any]:
    t0 = time.perf_counter()
    result = f(*args)
    return {"result": result, "seconds": time.perf_counter() - t0, "host": os.uname().nodename}


def _slab_task(path: str, workdir: str, k: int, options: tuple) -> Dict[str, Any]:
    """Pass 1 of slab part ``k`` (a Dask task; idempotent)."""
    return _timed(_crease.slab_step, path, workdir, k, *options)


def _select_task(workdir: str, options: tuple, _parts: Any) -> Dict[str, Any]:
    """The global selection, after every part (``_parts``: their results)."""
    return _timed(_crease.select_step, workdir, *options)


def _stitch_task(workdir: str, out: str, options: tuple, keep: bool, _sel: Any) -> Dict[str, Any]:
    """The final pass into ``out``, after the selection."""
    return _timed(_crease.stitch_step, workdir, out, *options, keep)


def extract(
    source: str,
    level: Optional[float],
    out: str,
    *,
    client: Any,
    slab_slices: Optional[int] = None,
    workdir: Optional[str] = None,
    keep: bool = False,
    gradient: str = "reliable",
    method: str = "mergesharp",
    paper: bool = False,
    threads: int = 1,
    retries: int = 2,
) -> Dict[str, Any]:
    """Meshes the volume file ``source`` at ``level`` (None: ISO50) into the
    mesh file ``out`` on the Dask ``client``'s workers.

    ``slab_slices``: cube slabs per pass-1 task (default: about two tasks
    per worker). ``threads``: threads per task. ``retries``: Dask retries of
    a task whose worker was lost. Returns a report: the mesh counts, the
    number of parts, and each task's seconds and host.
    """
    source = os.path.abspath(os.fspath(source))
    out = os.path.abspath(os.fspath(out))
    options = _options(gradient, method, paper, threads)
    nz = _crease.volume_dims(source)[2]
    slabs = max(nz - 1, 1)
    if slab_slices is None:
        workers = max(len(client.scheduler_info().get("workers", {})), 1)
        parts = min(slabs, 2 * workers)
    else:
        if int(slab_slices) < 1:
            raise ValueError(f"slab_slices must be at least 1, got {slab_slices}")
        parts = math.ceil(slabs / int(slab_slices))
    made = workdir is None
    if made:
        workdir = tempfile.mkdtemp(prefix=".crease-steps-", dir=os.path.dirname(out))
    workdir = os.path.abspath(os.fspath(workdir))
    try:
        t0 = time.perf_counter()
        _crease.plan_steps(source, workdir, parts, level, *options)
        plan_s = time.perf_counter() - t0
        slab_futures = [
            client.submit(_slab_task, source, workdir, k, options, retries=retries, pure=False)
            for k in range(parts)
        ]
        sel = client.submit(_select_task, workdir, options, slab_futures, retries=retries, pure=False)
        st = client.submit(_stitch_task, workdir, out, options, keep, sel, retries=retries, pure=False)
        stitched = st.result()
        slab_results = client.gather(slab_futures)
        selected = sel.result()
    finally:
        if made and not keep:
            shutil.rmtree(workdir, ignore_errors=True)
    report = json.loads(stitched["result"])
    report["parts"] = parts
    report["tasks"] = {
        "plan": {"seconds": plan_s},
        "slab": [{"seconds": r["seconds"], "host": r["host"]} for r in slab_results],
        "select": {"seconds": selected["seconds"], "host": selected["host"]},
        "stitch": {"seconds": stitched["seconds"], "host": stitched["host"]},
    }
    return report
