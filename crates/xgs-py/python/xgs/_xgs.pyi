"""Type stubs of the compiled core (xgs._xgs)."""

from os import PathLike
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike]
_F32 = npt.NDArray[np.float32]

class XgsError(Exception):
    """An xgs operation failed (corrupt file, GPU error, …); the message says what and where."""

def version() -> str: ...
_Features = Union[_F32, Tuple[np.ndarray, _F32]]
_Config = Union[None, Dict[str, Any], _Path]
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
    def viewer_page(self, max_gaussians: int = 500000) -> str:
        """The splat viewer with this map as one self-contained HTML page."""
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
    def threshold(self, embedding: _F32, negatives: _F32) -> float:
        """The prompt's calibrated threshold δ(p): midway between the margins over the negatives
        of the map's best-matching codeword and of its rival (another concept's best), at least
        0.5. ``relevance(...) > threshold(...)`` is the prompt's mask."""
    def relevance_image(self, camera: Camera, embedding: _F32, negatives: _F32) -> Dict[str, _F32]:
        """Pixel relevance R(x): relevance (H,W; 0 where uncovered), rgb (H,W,3), alpha (H,W)."""
    def entropy_tokens(self, m: int) -> Dict[str, np.ndarray]:
        """The m Gaussians of highest entropy of softmax(logits) over the L codewords:
        indices (M,) uint32, entropy (M,), positions (M,3), features (M,D)."""

class FrameResult:
    """What happened to one frame."""

    @property
    def index(self) -> int: ...
    @property
    def timestamp(self) -> float: ...
    @property
    def pose(self) -> List[List[float]]:
        """4×4 camera-to-world (OpenCV camera axes)."""
    @property
    def keyframe(self) -> bool: ...
    @property
    def lost(self) -> bool: ...
    @property
    def lost_reason(self) -> str: ...
    @property
    def iterations(self) -> int: ...
    @property
    def converged(self) -> bool: ...
    @property
    def gaussians(self) -> int: ...
    @property
    def keyframes(self) -> int: ...

class Perceiver:
    """The compiled Perceiver; use ``xgs.Perceiver`` (which adds the callbacks)."""

    def __init__(
        self,
        intrinsics: Dict[str, Any],
        config: _Config = None,
        mode: Optional[str] = None,
        adapter: Optional[str] = None,
    ) -> None: ...
    @property
    def intrinsics(self) -> Dict[str, Any]: ...
    @property
    def mode(self) -> str: ...
    @property
    def config_toml(self) -> str: ...
    @property
    def frames(self) -> int: ...
    def process(
        self,
        rgb: np.ndarray,
        depth: Optional[_F32] = None,
        timestamp: Optional[float] = None,
        prior_depth: Optional[_F32] = None,
        prior_pose: Optional[Any] = None,
        features: Optional[_Features] = None,
        gt_pose: Optional[Any] = None,
    ) -> FrameResult: ...
    def add_semantics(self, frame: int, features: _Features) -> None: ...
    def add_timing(self, name: str, ms: float, calls: int) -> None: ...
    def add_note(self, note: str) -> None: ...
    def map(self) -> Optional[Map]: ...
    def finish(self, refine: bool = True) -> Tuple[Map, Dict[str, Any]]: ...
    def save(self, out: _Path, compact_ply: bool = False) -> Dict[str, Any]: ...

class Sequence:
    """Frames of a sequence folder (or .mcap) as dicts of NumPy arrays."""

    @property
    def intrinsics(self) -> Dict[str, Any]: ...
    @property
    def layout(self) -> str: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[Dict[str, Any]]: ...
    def __next__(self) -> Dict[str, Any]:
        """index, timestamp, rgb (H,W,3) uint8; when present depth (H,W) float32 metres,
        gt_pose 4×4, prior_depth, prior_pose, features ((ids (H,W) uint16, table (R,D)) or
        (D,h,w))."""

def open(
    path: _Path,
    max_frames: Optional[int] = None,
    stride: int = 1,
    semantics: bool = True,
    prior_dir: Optional[_Path] = None,
    semantic_dir: Optional[_Path] = None,
) -> Sequence:
    """Opens a TUM / Replica / ScanNet / generic folder or an .mcap file (layout detected)."""

def synth(
    out: _Path,
    width: int = 96,
    height: int = 72,
    frames: int = 24,
    seed: int = 0,
    layout: str = "tum",
) -> str:
    """Writes the synthetic room (RGB, depth, ground truth, semantic inputs) in ``layout``
    (tum, replica, scannet, generic, mcap); returns the sequence's path."""

def run(
    seq: Optional[_Path],
    out: _Path,
    config: _Config = None,
    mode: Optional[str] = None,
    max_frames: Optional[int] = None,
    stride: int = 1,
    sequential: bool = False,
    refine: Optional[int] = None,
    downscale: Optional[int] = None,
    prior_dir: Optional[_Path] = None,
    simulate_prior: bool = False,
    prior_scale: float = 1.05,
    prior_noise: float = 0.02,
    semantic_dir: Optional[_Path] = None,
    no_semantics: bool = False,
    compact_ply: bool = False,
    force: bool = False,
    resume: bool = False,
    adapter: Optional[str] = None,
    progress: Optional[Callable[[Dict[str, Any]], None]] = None,
    command_line: Optional[str] = None,
) -> Dict[str, Any]:
    """``xgs run``'s core (output-folder policy, synthetic scene for ``seq=None``); use
    ``xgs.run``."""

def prepare_out(out: _Path, force: bool = False, resume: bool = False) -> None:
    """The output-folder policy of ``xgs run``: checks (and creates) ``out``; with ``force``,
    removes an earlier run's outputs there."""

def run_complete(out: _Path) -> bool:
    """Whether ``out`` holds a finished run."""

def viewer_page(path: _Path, max_gaussians: int = 500000) -> str:
    """The splat viewer of a run folder, map folder or PLY as one self-contained HTML page."""
