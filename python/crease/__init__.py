"""crease: isosurfaces with real sharp edges and corners from CT volumes.

RELIABLEGRAD (gradients kept only where they pass an AngleTest and a ScalarTest)
and MERGESHARP (per-cube vertices by least squares on the gradient planes of an
8×8×8 neighbourhood, Dual Marching Cubes, selection and merging of sharp
vertices), after Bhattacharya, Wenger et al., "Constructing isosurfaces with
sharp features from scalar data".

>>> import crease, numpy as np
>>> mesh = crease.extract(np.random.rand(40, 40, 40), 0.5)
>>> mesh.vertices.shape[1], mesh.faces.shape[1]
(3, 3)

Axis convention (as tifffile, pydicom stacks and scikit-image give volumes):

* a volume is a 3-D array shaped ``(Z, Y, X)``: ``volume[k, j, i]`` is the
  sample at column ``i``, row ``j`` of slice ``k``;
* ``spacing`` follows the array's axes, ``(dz, dy, dx)``, as in
  ``skimage.measure.marching_cubes``;
* mesh vertices are world points ``(x, y, z)`` = ``(i·dx, j·dy, k·dz)``, the
  order of PLY/STL files, trimesh and PyVista. scikit-image's vertices are in
  array order ``(z, y, x)``: ``skimage_verts[:, ::-1]`` are comparable to
  ``mesh.vertices``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np

from . import _crease

__all__ = ["extract", "extract_file", "Mesh", "__version__"]
__version__: str = _crease.__version__

ProgressArg = Union[bool, Callable[[str, int, int], Any], None]
PathLike = Union[str, "os.PathLike[str]"]


class Mesh:
    """A triangle mesh with MERGESHARP's sharp classes.

    Attributes
    ----------
    vertices : numpy.ndarray
        ``(N, 3)`` float32 world positions ``(x, y, z)``.
    faces : numpy.ndarray
        ``(M, 3)`` uint32 vertex indices; the right-hand normal points from
        the ≥ level side to the < level side (outward for a bright object).
    sharp : numpy.ndarray
        ``(N,)`` uint8: 0 smooth, 1 on a sharp edge, 2 a corner.
    report : dict
        What ``crease extract --report`` writes: the input, isovalue,
        parameters, counts, timings and memory of every stage. An empty dict
        for a mesh made by hand.
    """

    __slots__ = ("vertices", "faces", "sharp", "report")

    def __init__(
        self,
        vertices: Any,
        faces: Any,
        sharp: Any = None,
        report: Optional[dict] = None,
    ) -> None:
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(faces, dtype=np.uint32)
        if sharp is None:
            sharp = np.zeros(len(self.vertices), dtype=np.uint8)
        self.sharp = np.ascontiguousarray(sharp, dtype=np.uint8)
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices must be (N, 3), got shape {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must be (M, 3), got shape {self.faces.shape}")
        if self.sharp.shape != (len(self.vertices),):
            raise ValueError(
                f"sharp must hold one class per vertex: shape {self.sharp.shape} "
                f"for {len(self.vertices)} vertices"
            )
        self.report = dict(report or {})

    def __repr__(self) -> str:
        edge = int(np.count_nonzero(self.sharp == 1))
        corner = int(np.count_nonzero(self.sharp == 2))
        return (
            f"<crease.Mesh: {len(self.vertices)} vertices ({edge} edge, {corner} corner), "
            f"{len(self.faces)} faces>"
        )

    def save(self, path: PathLike) -> None:
        """Write the mesh in the format of ``path``'s extension.

        ``.ply`` (binary, with the ``sharp`` vertex property), ``.vtp`` (VTK
        XML, ``sharp`` as point data), ``.stl`` (binary), ``.off`` or ``.obj``.
        The file appears complete or not at all. ``OSError`` if it cannot be
        written, ``ValueError`` for an unknown extension.
        """
        _crease.save_mesh(os.fspath(path), self.vertices, self.faces, self.sharp)

    def sharp_edges(self, angle: float = 140.0, selective: bool = True) -> np.ndarray:
        """The sharp edges: ``(K, 2)`` uint32 vertex indices, lower first, sorted.

        SELECTIVEFINDSHARP (paper Section 7) by default: mesh edges whose
        dihedral angle is below ``angle`` degrees (180 = flat) and whose two
        ends MERGESHARP classed sharp; ``selective=False`` is FINDSHARP (any
        edge below the angle). The edges ``crease extract --edges`` writes.
        """
        return _crease.sharp_edges(
            self.vertices, self.faces, self.sharp, float(angle), bool(selective)
        )

    def to_trimesh(self) -> Any:
        """A ``trimesh.Trimesh`` (``pip install trimesh``), not processed
        (vertices neither merged nor reordered); ``sharp`` is in
        ``vertex_attributes``."""
        try:
            import trimesh
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Mesh.to_trimesh needs trimesh: pip install trimesh") from e
        return trimesh.Trimesh(
            vertices=self.vertices,
            faces=self.faces,
            vertex_attributes={"sharp": self.sharp},
            process=False,
        )

    def to_pyvista(self) -> Any:
        """A ``pyvista.PolyData`` (``pip install pyvista``) with ``sharp`` as
        point data."""
        try:
            import pyvista
        except ImportError as e:  # pragma: no cover - depends on the environment
            raise ImportError("Mesh.to_pyvista needs pyvista: pip install pyvista") from e
        cells = np.empty((len(self.faces), 4), dtype=np.int64)
        cells[:, 0] = 3
        cells[:, 1:] = self.faces
        poly = pyvista.PolyData(self.vertices, cells.ravel())
        poly.point_data["sharp"] = self.sharp
        return poly


def _progress_printer() -> Callable[[str, int, int], None]:
    """A progress callable that draws one line on stderr, a few times a second."""
    last = [0.0]

    def show(stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= 0.25 or done == total:
            last[0] = now
            end = "\n" if done == total else ""
            sys.stderr.write(f"\rcrease: {stage} {done}/{total}{end}")
            sys.stderr.flush()

    return show


def _progress(progress: ProgressArg) -> Optional[Callable[[str, int, int], Any]]:
    if progress is True:
        return _progress_printer()
    if progress is False or progress is None:
        return None
    if callable(progress):
        return progress
    raise ValueError(f"progress must be True, False or a callable, got {progress!r}")


def _level(level: Optional[float]) -> Optional[float]:
    if level is None:
        return None
    try:
        v = float(level)
    except (TypeError, ValueError):
        raise ValueError(f"level must be a number or None (ISO50), got {level!r}") from None
    if not np.isfinite(v):
        raise ValueError(f"level must be a finite number, got {level!r}")
    return v


def _spacing(spacing: Sequence[float], name: str = "spacing") -> Tuple[float, float, float]:
    try:
        s = tuple(float(v) for v in spacing)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three positive numbers, got {spacing!r}") from None
    if len(s) != 3 or not all(np.isfinite(v) and v > 0 for v in s):
        raise ValueError(f"{name} must be three finite positive numbers, got {spacing!r}")
    return s  # type: ignore[return-value]


def _threads(threads: int) -> int:
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads must be a whole number ≥ 0 (0 = every core), got {threads!r}")
    return int(threads)


def _prepare(volume: Any) -> Tuple[np.ndarray, Optional[str]]:
    """The array crease reads, and why it is a copy (None when it is not)."""
    copied = None
    if isinstance(volume, np.ndarray):
        a = volume
    else:
        a = np.asarray(volume)
        try:
            shared = np.shares_memory(a, volume)
        except (TypeError, ValueError):
            shared = False
        if not shared:
            copied = f"converted from {type(volume).__name__} by numpy.asarray"
    if a.dtype.kind not in "biuf":
        raise ValueError(
            f"volume: dtype {a.dtype} is not supported: crease reads integer, float and "
            f"bool arrays"
        )
    if a.ndim != 3:
        raise ValueError(
            f"volume must be a 3-D array shaped (Z, Y, X), got {a.ndim} dimension(s) "
            f"with shape {a.shape}"
        )
    if min(a.shape) < 2:
        raise ValueError(
            f"volume shape {a.shape}: crease needs at least 2 samples along each axis"
        )
    if a.dtype.kind == "b":
        a = a.view(np.uint8)
    if a.dtype == np.float16:
        a = a.astype(np.float32)
        copied = "float16 converted to float32"
    elif not a.dtype.isnative:
        a = a.astype(a.dtype.newbyteorder("="))
        copied = "non-native byte order converted"
    elif not a.flags.aligned:
        a = np.array(a, copy=True)
        copied = "unaligned memory copied"
    return a, copied


def extract(
    volume: Any,
    level: Optional[float] = None,
    *,
    spacing: Sequence[float] = (1.0, 1.0, 1.0),
    gradient: str = "reliable",
    method: str = "mergesharp",
    paper: bool = False,
    threads: int = 0,
    progress: ProgressArg = False,
) -> Mesh:
    """Mesh the isosurface ``volume == level`` with its sharp edges and corners.

    Parameters
    ----------
    volume : array_like
        A 3-D array shaped ``(Z, Y, X)`` of any integer, float or bool dtype
        (at least 2 samples along each axis, no NaN or infinity). Read in
        place, never copied, whatever its strides: C or Fortran order, views
        with steps or reversed axes, ``numpy.memmap``. A copy is made only
        for float16 (to float32), non-native byte order and unaligned memory;
        ``mesh.report["input"]["copied"]`` says why, or is None. Do not modify
        the array while ``extract`` runs.
    level : float, optional
        The isovalue. ``None`` (default) is ISO50, midway between the
        background and material peaks of the histogram (one extra pass over
        the array), as ``crease extract`` does.
    spacing : (dz, dy, dx)
        Sample spacing along the array's axes, as in scikit-image.
    gradient : {"reliable", "central"}
        RELIABLEGRAD, or plain central differences (the paper's baseline).
    method : {"mergesharp", "dc", "mc"}
        MERGESHARP, dual contouring, or marching cubes (no sharp features).
    paper : bool
        The paper's method as published (``crease extract --paper``).
    threads : int
        Worker threads; 0 is every core. The mesh is the same for any count.
    progress : bool or callable
        True draws a progress line on stderr; a callable is called as
        ``progress(stage, done, total)`` with stage ``"histogram"``,
        ``"slices"`` or ``"write"``. An exception it raises stops the run and
        propagates.

    Returns
    -------
    Mesh
        Vertices in world ``(x, y, z)`` (see the module's axis convention).

    Raises
    ------
    ValueError
        Bad parameters or arrays (not 3-D, empty, NaN, unsupported dtype).
    KeyboardInterrupt
        Ctrl-C: the run stops within a slice or so; nothing is kept.

    The GIL is released while crease works.
    """
    a, copied = _prepare(volume)
    (verts, faces, sharp), report = _crease.extract_array(
        a,
        _level(level),
        _spacing(spacing),
        str(gradient),
        str(method),
        bool(paper),
        _threads(threads),
        _progress(progress),
        copied,
    )
    return Mesh(verts, faces, sharp, json.loads(report))


def extract_file(
    path: PathLike,
    level: Optional[float] = None,
    *,
    out: Optional[PathLike] = None,
    spacing: Optional[Sequence[float]] = None,
    dims: Optional[Sequence[int]] = None,
    dtype: Optional[str] = None,
    endian: Optional[str] = None,
    header_bytes: Optional[int] = None,
    gradient: str = "reliable",
    method: str = "mergesharp",
    paper: bool = False,
    threads: int = 0,
    progress: ProgressArg = False,
) -> Union[Mesh, dict]:
    """Mesh a volume file, streaming it slice by slice as ``crease extract`` does.

    Memory stays flat in the number of slices: the volume is never loaded
    whole. Every input format of the command line: NRRD (``.nrrd``,
    ``.nhdr``), MetaImage (``.mhd``, ``.mha``), TIFF (multi-page, a folder or
    a glob of slices), VGStudio ``.vgi``, Zarr v2/v3 (an array directory, a
    one-array group, OME-Zarr level 0), raw (also ``.raw.zst``, ``.raw.gz``).

    Parameters
    ----------
    path : str or os.PathLike
        The volume file.
    level : float, optional
        The isovalue; ``None`` is ISO50 (one extra pass over the file).
    out : str or os.PathLike, optional
        Write the mesh there (``.ply``, ``.vtp``, ``.stl``, ``.off``,
        ``.obj``) as it is made, and return only the report: the mesh is then
        never held in memory. Without it the mesh is returned.
    spacing : (sx, sy, sz), optional
        Overrides the header's spacing. Note the order: a file's axes are
        x, y, z, as on the command line's ``--spacing``.
    dims, dtype, endian, header_bytes
        For headerless raw files: ``dims=(X, Y, Z)``, ``dtype`` one of
        ``u8 i8 u16 i16 u32 i32 f32 f64`` (or numpy names such as
        ``"uint16"``), ``endian`` ``"little"`` (default) or ``"big"``.
    gradient, method, paper, threads, progress
        As for :func:`extract`.

    Returns
    -------
    Mesh, or dict
        The mesh (with its ``report``); with ``out``, the report alone.

    Raises
    ------
    OSError
        The file cannot be read or written, or its contents are not a valid
        volume (``FileNotFoundError`` for a missing file).
    ValueError
        Bad parameters.
    """
    (arrays, report) = _crease.extract_file(
        os.fspath(path),
        None if out is None else os.fspath(out),
        _level(level),
        None if dims is None else tuple(int(d) for d in dims),
        dtype,
        endian,
        header_bytes,
        None if spacing is None else _spacing(spacing),
        str(gradient),
        str(method),
        bool(paper),
        _threads(threads),
        _progress(progress),
    )
    rep = json.loads(report)
    if arrays is None:
        return rep
    verts, faces, sharp = arrays
    return Mesh(verts, faces, sharp, rep)
