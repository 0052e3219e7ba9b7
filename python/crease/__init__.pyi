"""Type hints of crease's public API (the docstrings are in __init__.py)."""

import os
from typing import Any, Callable, Optional, Sequence, Union, overload, Literal

import numpy as np
import numpy.typing as npt

__version__: str

_Progress = Union[bool, Callable[[str, int, int], Any], None]
_Path = Union[str, "os.PathLike[str]"]
_Gradient = Literal["reliable", "central"]
_Method = Literal["mergesharp", "dc", "mc"]

class Mesh:
    """A triangle mesh with MERGESHARP's sharp classes (vertices in world x, y, z)."""

    vertices: npt.NDArray[np.float32]
    faces: npt.NDArray[np.uint32]
    sharp: npt.NDArray[np.uint8]
    report: dict
    def __init__(
        self,
        vertices: npt.ArrayLike,
        faces: npt.ArrayLike,
        sharp: Optional[npt.ArrayLike] = ...,
        report: Optional[dict] = ...,
    ) -> None: ...
    def save(self, path: _Path) -> None:
        """Write .ply, .vtp, .stl, .off or .obj (by extension), atomically."""
    def sharp_edges(self, angle: float = ..., selective: bool = ...) -> npt.NDArray[np.uint32]:
        """SELECTIVEFINDSHARP's edges, (K, 2) vertex indices."""
    def to_trimesh(self) -> Any:
        """A trimesh.Trimesh (sharp in vertex_attributes)."""
    def to_pyvista(self) -> Any:
        """A pyvista.PolyData (sharp as point data)."""

def extract(
    volume: npt.ArrayLike,
    level: Optional[float] = ...,
    *,
    spacing: Sequence[float] = ...,
    gradient: _Gradient = ...,
    method: _Method = ...,
    paper: bool = ...,
    threads: int = ...,
    progress: _Progress = ...,
) -> Mesh:
    """Mesh a 3-D array shaped (Z, Y, X), read in place; spacing (dz, dy, dx)."""

@overload
def extract_file(
    path: _Path,
    level: Optional[float] = ...,
    *,
    out: None = ...,
    spacing: Optional[Sequence[float]] = ...,
    dims: Optional[Sequence[int]] = ...,
    dtype: Optional[str] = ...,
    endian: Optional[str] = ...,
    header_bytes: Optional[int] = ...,
    gradient: _Gradient = ...,
    method: _Method = ...,
    paper: bool = ...,
    threads: int = ...,
    progress: _Progress = ...,
) -> Mesh:
    """Stream a volume file into a Mesh."""

@overload
def extract_file(
    path: _Path,
    level: Optional[float] = ...,
    *,
    out: _Path,
    spacing: Optional[Sequence[float]] = ...,
    dims: Optional[Sequence[int]] = ...,
    dtype: Optional[str] = ...,
    endian: Optional[str] = ...,
    header_bytes: Optional[int] = ...,
    gradient: _Gradient = ...,
    method: _Method = ...,
    paper: bool = ...,
    threads: int = ...,
    progress: _Progress = ...,
) -> dict:
    """Stream a volume file into the mesh file `out`; returns the report."""
