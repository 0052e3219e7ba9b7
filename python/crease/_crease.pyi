"""The native half of crease (PyO3). Use the functions of ``crease`` instead:
they check their arguments and document them; these take them as checked."""

from typing import Any, Callable, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

_Arrays = Tuple[
    npt.NDArray[np.float32],  # vertices (N, 3), world (x, y, z)
    npt.NDArray[np.uint32],  # faces (M, 3)
    npt.NDArray[np.uint8],  # sharp (N,)
]
_Progress = Optional[Callable[[str, int, int], Any]]

def extract_array(
    volume: np.ndarray,
    level: Optional[float],
    spacing: Tuple[float, float, float],
    gradient: str,
    method: str,
    paper: bool,
    threads: int,
    progress: _Progress,
    copied: Optional[str],
) -> Tuple[_Arrays, str]:
    """Mesh a 3-D array shaped (Z, Y, X), read in place; spacing (dz, dy, dx).
    Returns the mesh arrays and the report as JSON text."""

def extract_file(
    path: str,
    out: Optional[str],
    level: Optional[float],
    dims: Optional[Tuple[int, int, int]],
    dtype: Optional[str],
    endian: Optional[str],
    header_bytes: Optional[int],
    spacing: Optional[Tuple[float, float, float]],
    gradient: str,
    method: str,
    paper: bool,
    threads: int,
    progress: _Progress,
) -> Tuple[Optional[_Arrays], str]:
    """Stream a volume file like ``crease extract``: the mesh arrays (None
    when ``out`` was written) and the report as JSON text."""

def save_mesh(
    path: str,
    vertices: npt.NDArray[np.float32],
    faces: npt.NDArray[np.uint32],
    sharp: npt.NDArray[np.uint8],
) -> None:
    """Write a mesh in the format of the path's extension."""

def sharp_edges(
    vertices: npt.NDArray[np.float32],
    faces: npt.NDArray[np.uint32],
    sharp: npt.NDArray[np.uint8],
    angle: float,
    selective: bool,
) -> npt.NDArray[np.uint32]:
    """(SELECTIVE)FINDSHARP's edges as (K, 2) vertex indices."""

def plan_steps(
    path: str, workdir: str, parts: int, level: Optional[float],
    gradient: str, method: str, paper: bool, threads: int,
) -> str:
    """Write the plan of a run cut into ``parts`` slab parts; its JSON text."""

def volume_dims(path: str) -> Tuple[int, int, int]:
    """A volume file's grid size (X, Y, Z), from its header."""

def slab_step(
    path: str, workdir: str, k: int, gradient: str, method: str, paper: bool, threads: int,
    progress: Optional[Callable[[str, int, int], Any]] = ...,
) -> str:
    """Pass 1 of slab part ``k``; its counts as JSON text. ``progress(stage,
    done, total)`` after each slice read; an exception from it stops the step."""

def select_step(
    workdir: str, gradient: str, method: str, paper: bool, threads: int,
) -> Tuple[int, int]:
    """The global selection: (candidates, selected)."""

def stitch_step(
    workdir: str, out: str, gradient: str, method: str, paper: bool, threads: int, keep: bool,
    progress: Optional[Callable[[str, int, int], Any]] = ...,
) -> str:
    """Write the mesh file of the parts; the mesh counts as JSON text.
    ``progress(stage, done, total)`` as the mesh is written; an exception
    from it stops the step and nothing is written."""

def remove_parts(workdir: str) -> None:
    """Remove the parts, the selection and killed steps' temporary files."""
