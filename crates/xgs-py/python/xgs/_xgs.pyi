"""Type stubs of the compiled core (xgs._xgs)."""

from os import PathLike
from typing import Dict, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_F32 = npt.NDArray[np.float32]

class XgsError(Exception):
    """An xgs operation failed (corrupt file, GPU error, …); the message says what and where."""

def version() -> str: ...
def adapter() -> str:
    """The GPU adapter xgs uses (opened on first use; ``$XGS_ADAPTER`` picks one by name)."""

class Camera:
    """Pinhole camera, OpenCV axes (x right, y down, z forward), world-to-camera pose."""

    def __init__(
        self,
        width: int,
        height: int,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        world_to_camera: Optional[Sequence[Sequence[float]]] = None,
        near: float = 0.01,
        far: float = 1000.0,
    ) -> None: ...
    @staticmethod
    def look_at(
        eye: Sequence[float],
        target: Sequence[float],
        width: int,
        height: int,
        fx: float,
        fy: Optional[float] = None,
    ) -> "Camera":
        """A camera at ``eye`` looking at ``target`` (world z up), centred principal point."""
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def intrinsics(self) -> list: ...
    @property
    def world_to_camera(self) -> list: ...

class Map:
    """A Gaussian map, optionally semantic (per-Gaussian codebook logits + L×D codebook)."""

    @staticmethod
    def load(path: _Path) -> "Map":
        """Reads a map folder (map.json, map.ply, codebook.npy).

        Raises FileNotFoundError for a missing folder or file, XgsError for a corrupt one."""
    @staticmethod
    def from_arrays(
        positions: _F32,
        scales: _F32,
        rotations: _F32,
        opacities: _F32,
        colours: _F32,
        logits: Optional[_F32] = None,
        codebook: Optional[_F32] = None,
        encoder: str = "unknown",
    ) -> "Map":
        """Builds a map from float32 arrays: positions (N,3), scales (N,3) > 0 in world units,
        rotations (N,4) w,x,y,z, opacities (N,) in [0,1], colours (N,3) RGB; logits (N,L)
        with codebook (L,D). Raises TypeError for a wrong dtype or rank, ValueError for a
        wrong shape or a non-finite value."""
    def save(self, path: _Path) -> None:
        """Writes the map folder, each file atomically, the manifest last."""
    def __len__(self) -> int: ...
    @property
    def codewords(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def encoder(self) -> Optional[str]: ...
    @property
    def positions(self) -> _F32: ...
    @property
    def scales(self) -> _F32: ...
    @property
    def rotations(self) -> _F32: ...
    @property
    def opacities(self) -> _F32: ...
    @property
    def colours(self) -> _F32: ...
    @property
    def sh(self) -> _F32: ...
    @property
    def logits(self) -> _F32: ...
    @property
    def codebook(self) -> _F32: ...
    def codebook_weights(self) -> _F32:
        """(N, L) softmax of the logits."""
    def decode_features(self, normalize: bool = False) -> _F32:
        """(N, D) decoded features Eᵀ softmax(z), optionally L2-normalised."""
    def render(self, camera: Camera, decode: bool = False) -> Dict[str, _F32]:
        """GPU render: rgb (H,W,3), depth (H,W), alpha (H,W), weights (H,W,L) for semantic
        maps, and features (H,W,D) with ``decode=True``."""
    def relevance(self, embedding: _F32, negatives: _F32) -> _F32:
        """(N,) relevance per Gaussian: min over the negatives of softmax(10·[f̃·t⁺, f̃·t⁻])₀.

        ``embedding`` (D,) float32, ``negatives`` (K, D) float32 (normalised here)."""
    def relevance_image(self, camera: Camera, embedding: _F32, negatives: _F32) -> Dict[str, _F32]:
        """Pixel relevance R(x): relevance (H,W; 0 where uncovered), rgb (H,W,3), alpha (H,W)."""
    def entropy_tokens(self, m: int) -> Dict[str, np.ndarray]:
        """The m Gaussians of highest entropy of softmax(logits) over the L codewords:
        indices (M,) uint32, entropy (M,), positions (M,3), features (M,D)."""
