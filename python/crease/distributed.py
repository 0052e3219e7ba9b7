"""crease on ``dask.distributed``: one volume meshed by many workers.

``crease.distributed.extract(source, level, out, client=client)`` runs the
steps of ``crease plan / slab / select / stitch`` (docs/distributed.md) as
ordinary Dask tasks on a ``Client`` you made (``LocalCluster``,
``SLURMCluster`` from dask-jobqueue, ``KubeCluster`` from dask-kubernetes):
pass 1 of each slab part on any worker, then the global selection and the
stitch (the final pass). The mesh file is byte for byte the one
``crease.extract_file(source, level, out)`` (and ``crease extract``) writes
with the same options, whatever the number of workers, parts and threads.

Restartable: every task writes its files under temporary names inside the
work directory and renames them when complete (the stitch renames the mesh
from there to ``out``), so a task Dask reruns after its worker was lost
writes the same bytes, and ``out`` is either absent (or as it was) or the
whole mesh. The work directory must be on storage every worker and the
client see (by default a hidden folder beside ``out``); it is removed when
the run ends, successfully or not, unless ``keep=True``.

Nothing is left behind on an error: the first failed task raises its
exception here (``OSError`` for an unreadable or damaged volume,
``ValueError`` for bad parameters, as ``extract_file``); the other tasks
stop at their next slice, and the work directory goes with them.

``progress=True`` shows Dask's own progress bar
(``distributed.progress``); the tasks are ordinary ones, so the dashboard
shows them too (``crease-slab-*``, ``crease-select-*``, ``crease-stitch-*``).
The report carries each task's seconds, host, process and peak memory.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import shutil
import signal
import socket
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

from . import _crease

__all__ = ["extract"]

#: Test hook (read by ``extract`` in the client process): ``slab:K@MARKER``
#: or ``stitch@MARKER`` makes the first attempt of that task kill its own
#: worker process with SIGKILL once it is halfway through and its temporary
#: file exists; the file MARKER records that attempt, so the rerun
#: Dask schedules completes. For testing that a lost worker is survived.
KILL_ENV = "CREASE_DASK_TEST_KILL"

#: The file that tells the tasks still running to stop (another one failed).
_ABORT = ".crease-abort"

Options = Tuple[str, str, bool, int]
Kill = Optional[Tuple[str, int, str]]


def _options(gradient: str, method: str, paper: bool, threads: int) -> Options:
    return (gradient, method, bool(paper), int(threads))


def _kill_hook() -> Kill:
    """The ``KILL_ENV`` hook as (task, part, marker), or None."""
    spec = os.environ.get(KILL_ENV)
    if not spec:
        return None
    m = re.fullmatch(r"(slab):(\d+)@(.+)|(stitch)@(.+)", spec)
    if m is None:
        raise ValueError(f"{KILL_ENV}: expected 'slab:K@MARKER' or 'stitch@MARKER', got {spec!r}")
    if m.group(1):
        return ("slab", int(m.group(2)), m.group(3))
    return ("stitch", -1, m.group(5))


def _status_kib(field: str) -> Optional[int]:
    """A ``/proc/self/status`` memory field (``VmHWM``, ``VmRSS``) in KiB."""
    try:
        with open("/proc/self/status") as f:
            m = re.search(rf"^{field}:\s+(\d+) kB", f.read(), re.M)
    except OSError:
        return None
    return int(m.group(1)) if m else None


def _reset_peak_rss() -> bool:
    """Resets this process's peak resident set (Linux: ``clear_refs`` 5)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _stopper(workdir: str, kill: Kill, task: str, k: int, temp: str,
             kill_at: int) -> Callable[[str, int, int], None]:
    """The progress callable of a task: stops it (an exception) when the run
    was aborted, and carries out the test hook ``kill``."""
    armed = kill is not None and kill[0] == task and kill[1] == k
    looked = time.monotonic()

    def check(stage: str, done: int, total: int) -> None:
        nonlocal armed, looked
        now = time.monotonic()
        if now - looked > 0.25:  # a stat on shared storage, four times a second
            looked = now
            _refuse_if_aborted(workdir)
        if armed and done >= kill_at:
            armed = False
            if not os.path.exists(temp):
                raise RuntimeError(f"{KILL_ENV}: {temp} is not being written at {stage} {done}")
            try:
                fd = os.open(kill[2], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                return  # the rerun: complete it
            os.write(fd, f"{task} {k} killed pid {os.getpid()} at {stage} {done}/{total}\n".encode())
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)

    return check


def _task(f: Callable[..., Any], *args: Any, **kwargs: Any) -> Dict[str, Any]:
    """Runs one step with its time, host, process and memory.

    ``rss_start`` is the worker process's resident set when the task
    started and ``rss_peak`` its peak during the task (Linux: ``VmHWM``,
    reset at the start), in bytes; None where ``/proc`` cannot tell. With one
    thread per worker, ``rss_peak - rss_start`` is what the task took.
    """
    reset = _reset_peak_rss()
    rss0 = _status_kib("VmRSS")
    t0 = time.perf_counter()
    result = f(*args, **kwargs)
    seconds = time.perf_counter() - t0
    hwm = _status_kib("VmHWM") if reset else None
    return {"result": result, "seconds": seconds, "host": socket.gethostname(),
            "pid": os.getpid(), "rss_start": None if rss0 is None else rss0 * 1024,
            "rss_peak": None if hwm is None else hwm * 1024}


def _refuse_if_aborted(workdir: str) -> None:
    if os.path.exists(os.path.join(workdir, _ABORT)):
        raise RuntimeError("crease.distributed: stopped, another task of the run failed")


def _slab_task(path: str, workdir: str, k: int, options: Options, kill: Kill,
               kill_at: int) -> Dict[str, Any]:
    """Pass 1 of slab part ``k`` (a Dask task; idempotent)."""
    _refuse_if_aborted(workdir)
    temp = os.path.join(workdir, f"part-{k:05d}.bin.tmp.{os.getpid()}")
    stop = _stopper(workdir, kill, "slab", k, temp, kill_at)
    return _task(_crease.slab_step, path, workdir, k, *options, progress=stop)


def _select_task(workdir: str, options: Options, _parts: Any) -> Dict[str, Any]:
    """The global selection, after every part (``_parts``: their results)."""
    _refuse_if_aborted(workdir)
    return _task(_crease.select_step, workdir, *options)


def _stitch_task(workdir: str, out: str, options: Options, kill: Kill,
                 _sel: Any) -> Dict[str, Any]:
    """The final pass, after the selection: the mesh is written into the
    work directory and renamed to ``out`` when complete (idempotent; the
    parts stay until the client removes them)."""
    _refuse_if_aborted(workdir)
    name = os.path.basename(out)
    staged = os.path.join(workdir, name)
    temp = os.path.join(workdir, f".{name}.crease-tmp-{os.getpid()}")
    stop = _stopper(workdir, kill, "stitch", -1, temp, 0)
    r = _task(_crease.stitch_step, workdir, staged, *options, True, progress=stop)
    _move(staged, out)
    return r


def _move(staged: str, out: str) -> None:
    """Renames ``staged`` to ``out``; across file systems, through a copy
    beside ``out`` renamed into place (``out`` is never partial)."""
    try:
        os.replace(staged, out)
        return
    except OSError as e:
        if e.errno != errno.EXDEV:
            raise
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(out)}.", dir=os.path.dirname(out))
    os.close(fd)
    try:
        shutil.copyfile(staged, tmp)
        os.replace(tmp, out)
    except BaseException:
        os.unlink(tmp)
        raise
    os.unlink(staged)


def _stop(workdir: str, futures: List[Any]) -> None:
    """After a failure: tells the tasks still running to stop (the abort
    file) and waits until none runs, so that nothing writes into the work
    directory once it is removed."""
    from distributed import wait

    abort = os.path.join(workdir, _ABORT)
    try:
        with open(abort, "w"):
            pass
    except OSError:
        return
    try:
        wait(futures, timeout=600)
    except Exception:  # noqa: BLE001 - a timeout or a lost client: clean up anyway
        pass
    try:
        os.unlink(abort)  # a work directory kept can be run again
    except OSError:
        pass


def _clean(workdir: str, made: bool, out: str) -> None:
    """Removes what the run left in ``workdir``: all of it when it was made
    here, else the parts, the selection, the staged mesh and the temporary
    files of killed tasks (the plan stays)."""
    if made:
        shutil.rmtree(workdir, ignore_errors=True)
        return
    if os.path.exists(os.path.join(workdir, "plan.json")):
        _crease.remove_parts(workdir)  # with every step's temporary files
    for p in (os.path.join(workdir, os.path.basename(out)), os.path.join(workdir, _ABORT)):
        try:
            os.unlink(p)
        except FileNotFoundError:
            pass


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
    retries: int = 1,
    progress: bool = False,
) -> Dict[str, Any]:
    """Meshes the volume file ``source`` at ``level`` (None: ISO50) into the
    mesh file ``out`` (format by extension) on the Dask ``client``'s workers.

    Parameters
    ----------
    slab_slices
        Cube slabs per pass-1 task (default: about two tasks per worker).
        A task's memory is its sliding windows (a few slices), whatever this.
    workdir
        The work directory, on storage every worker sees (default: a new
        hidden folder beside ``out``, removed at the end). One given is
        kept, with its plan; the parts and temporary files go unless ``keep``.
    keep
        Keep the parts, the selection and the work directory.
    gradient, method, paper
        As ``crease.extract_file`` (the same bytes with the same options).
    threads
        Threads per task (the bytes do not depend on it).
    retries
        Dask retries of a task that raised (a transient I/O error). A task
        whose worker was lost is rerun by Dask whatever this (up to the
        scheduler's ``distributed.scheduler.allowed-failures``).
    progress
        Show Dask's progress bar (``distributed.progress``) until the tasks
        are done.

    Returns
    -------
    dict
        The run's counts (``mesh``, ``gradients``, ``selection``), ``parts``,
        and ``tasks``: ``plan`` (seconds, in the client), ``slab`` (one per
        part, in order), ``select`` and ``stitch``, each with ``seconds``,
        ``host``, ``pid``, ``rss_start`` and ``rss_peak`` (the worker
        process's resident set at the task's start and its peak during the
        task, bytes; None where unknown), and for the slabs ``part_bytes``
        (their part's records, compressed).

    Raises
    ------
    OSError
        An unreadable or damaged volume, an output that cannot be written.
    ValueError
        Bad parameters.
    """
    from distributed import progress as dask_progress

    source = os.path.abspath(os.fspath(source))
    out = os.path.abspath(os.fspath(out))
    options = _options(gradient, method, paper, threads)
    kill = _kill_hook()
    nz = _crease.volume_dims(source)[2]
    slabs = max(nz - 1, 1)
    if slab_slices is None:
        workers = max(len(client.scheduler_info().get("workers", {})), 1)
        parts = min(slabs, 2 * workers)
    else:
        if int(slab_slices) < 1:
            raise ValueError(f"slab_slices must be at least 1, got {slab_slices}")
        parts = math.ceil(slabs / int(slab_slices))
    if os.path.isdir(out):
        raise IsADirectoryError(f"{out} is a directory; give a file name for the output")
    made = workdir is None
    if made:
        workdir = tempfile.mkdtemp(prefix=".crease-steps-", dir=os.path.dirname(out))
    workdir = os.path.abspath(os.fspath(workdir))
    futures: List[Any] = []
    planned = False
    try:
        t0 = time.perf_counter()
        plan = json.loads(_crease.plan_steps(source, workdir, parts, level, *options))
        plan_s = time.perf_counter() - t0
        planned = True
        for k, (first, end) in enumerate(plan["slabs"]):
            # The hook's point: halfway through the slices the part reads.
            kill_at = (first + end) // 2 + 1
            futures.append(client.submit(_slab_task, source, workdir, k, options, kill, kill_at,
                                         retries=retries, pure=False,
                                         key=f"crease-slab-{k}-{plan['id']}-{os.urandom(4).hex()}"))
        slab_futures = list(futures)
        tag = f"{plan['id']}-{os.urandom(4).hex()}"
        sel = client.submit(_select_task, workdir, options, slab_futures, retries=retries,
                            pure=False, key=f"crease-select-{tag}")
        futures.append(sel)
        st = client.submit(_stitch_task, workdir, out, options, kill, sel, retries=retries,
                           pure=False, key=f"crease-stitch-{tag}")
        futures.append(st)
        if progress:
            dask_progress(futures)
        stitched = st.result()
        slab_results = client.gather(slab_futures)
        selected = sel.result()
    except BaseException:
        if futures:
            _stop(workdir, futures)
        if not keep and (made or planned):
            _clean(workdir, made, out)
        raise
    if not keep:
        _clean(workdir, made, out)

    def task(r: Dict[str, Any]) -> Dict[str, Any]:
        return {key: r[key] for key in ("seconds", "host", "pid", "rss_start", "rss_peak")}

    report = json.loads(stitched["result"])
    report["parts"] = parts
    report["tasks"] = {
        "plan": {"seconds": plan_s},
        "slab": [dict(task(r), part_bytes=json.loads(r["result"])["record_bytes"])
                 for r in slab_results],
        "select": task(selected),
        "stitch": task(stitched),
    }
    return report
