"""xgs: perceive and think through 3D Gaussian Splatting.

The compiled core (``xgs._xgs``, Rust + WGSL on wgpu; the shaders are compiled into it) holds
the Perceiver (online Gaussian-splatting SLAM), the map, the renderer and the Thinker's
kernels. This package re-exports it and adds what runs in Python: the Perceiver's callbacks
(:class:`Perceiver`), whole runs (:func:`run`, ``python -m xgs run``), many runs on Ray
(:mod:`xgs.batch`), and the encoders and VLM adapters of :mod:`xgs.thinker`.

Quick start::

    import numpy as np, xgs
    seq = xgs.open("rgbd_dataset_freiburg1_xyz", max_frames=50)
    p = xgs.Perceiver(seq.intrinsics, config={"parallel": False})
    for f in seq:
        r = p.process(f["rgb"], f["depth"], timestamp=f["timestamp"])
    m, metrics = p.finish()
    img = m.render(xgs.Camera.look_at(eye=[0, -2, 1], target=[0, 0, 0.5],
                                      width=320, height=240, fx=250))["rgb"]
"""

import os as _os

# Mesa's device-select Vulkan layer prints "error: XDG_RUNTIME_DIR is invalid" (twice) when
# the GPU is opened on a machine without a display; the CLI turns the layer off the same way.
_os.environ.setdefault("NODEVICE_SELECT", "1")

import threading as _threading  # noqa: E402
import time as _time  # noqa: E402
from concurrent.futures import ThreadPoolExecutor as _Pool  # noqa: E402
from pathlib import Path as _Path  # noqa: E402
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple, Union  # noqa: E402

import numpy as _np  # noqa: E402

from . import _outdir  # noqa: E402
from ._xgs import (  # noqa: E402
    Camera,
    FrameResult,
    Map,
    Sequence,
    XgsError,
    adapter,
    open,
    synth,
    version,
)
from ._xgs import Perceiver as _CorePerceiver  # noqa: E402
from ._xgs import run as _core_run  # noqa: E402
from ._xgs import viewer_page as _viewer_page  # noqa: E402

__version__ = version()
__all__ = [
    "Camera",
    "FrameResult",
    "Map",
    "Perceiver",
    "Sequence",
    "XgsError",
    "adapter",
    "intrinsics",
    "open",
    "run",
    "synth",
    "version",
    "view",
    "View",
    "__version__",
]


def intrinsics(k: Any, width: Optional[int] = None, height: Optional[int] = None) -> Dict[str, Any]:
    """Normalises a camera description to ``{fx, fy, cx, cy, width, height}`` (OpenCV: integer
    pixel centres, as in ``camera.toml`` and every dataset calibration).

    Accepts a mapping or an object with ``fx, fy, cx, cy`` (or ``ppx, ppy``, as
    ``pyrealsense2.intrinsics``) and ``width, height``; a ROS ``CameraInfo`` (``k``: 9 values,
    ``width``, ``height``); or a 3×3 matrix K with ``width`` and ``height`` given here.
    """

    def get(name: str) -> Any:
        if isinstance(k, Mapping):
            return k.get(name)
        return getattr(k, name, None)

    if isinstance(k, (list, tuple, _np.ndarray)) and _np.shape(k) == (3, 3):
        if width is None or height is None:
            raise ValueError("intrinsics: a 3×3 K needs width and height")
        m = _np.asarray(k, dtype=float)
        return {"fx": m[0, 0], "fy": m[1, 1], "cx": m[0, 2], "cy": m[1, 2],
                "width": int(width), "height": int(height)}
    kk = get("k") if get("k") is not None else get("K")
    out: Dict[str, Any] = {}
    if get("fx") is not None:
        out = {"fx": get("fx"), "fy": get("fy"),
               "cx": get("cx") if get("cx") is not None else get("ppx"),
               "cy": get("cy") if get("cy") is not None else get("ppy")}
    elif kk is not None:
        m = _np.asarray(kk, dtype=float).reshape(3, 3)
        out = {"fx": m[0, 0], "fy": m[1, 1], "cx": m[0, 2], "cy": m[1, 2]}
    else:
        raise ValueError(
            "intrinsics: expected fx, fy, cx, cy (or ppx, ppy), a ROS CameraInfo's k, or a 3×3 K"
        )
    w = width if width is not None else get("width")
    h = height if height is not None else get("height")
    if w is None or h is None:
        raise ValueError("intrinsics: width and height are missing")
    out["width"], out["height"] = int(w), int(h)
    for key in ("fx", "fy", "cx", "cy"):
        if out[key] is None:
            raise ValueError(f"intrinsics: {key} is missing")
        out[key] = float(out[key])
    return out


_Features = Union[_np.ndarray, Tuple[_np.ndarray, _np.ndarray]]


class Perceiver:
    """Online Gaussian-splatting SLAM fed frame by frame from NumPy (a camera loop, a ROS 2
    node, your own VFM): the Rust front door ``xgs_core::Perceiver``.

    ``Perceiver(intrinsics, config=None, mode=None, prior=None, encoder=None, adapter=None)``

    - ``intrinsics``: anything :func:`intrinsics` takes (e.g. ``xgs.open(seq).intrinsics``, a
      ``pyrealsense2.intrinsics``, a ROS ``CameraInfo``).
    - ``config``: ``None`` (defaults), a dict of ``xgs config``'s keys (``{"parallel": False,
      "tracking": {"iterations": 50}}``) or a TOML path. Unknown keys are ``ValueError``s.
    - ``mode``: ``"rgbd"``, ``"rgb_prior"`` or ``"rgb"`` (overrides the config's).
    - ``prior``: ``callable(rgb) -> (depth, pose | None)`` for RGB + prior mode, called for
      every frame that brings no prior of its own (depth (H, W) float32 metres or None, pose
      a 4×4 camera-to-world or None).
    - ``encoder``: ``callable(rgb) -> features`` for semantics, called for keyframes only, on
      a worker thread: a slow encoder delays semantics, never tracking. Features are a
      ``(D, h, w)`` float32 array or a region table ``(ids (H, W) ints, table (R, D)
      float32)``; 65535 marks unlabelled pixels.
    - ``adapter``: the GPU (name substring or ``"#N"``), when this call opens it.

    The callbacks' time is in the metrics (``prior_callback``, ``encoder_callback``). GPU work
    runs with the GIL released; Ctrl-C raises ``KeyboardInterrupt`` within a second and
    leaves the Perceiver usable (``finish()`` waits for the interrupted frame).
    """

    def __init__(
        self,
        intrinsics: Any,
        config: Union[None, Dict[str, Any], str, "_os.PathLike[str]"] = None,
        mode: Optional[str] = None,
        prior: Optional[Callable[[_np.ndarray], Tuple[Optional[_np.ndarray], Optional[_np.ndarray]]]] = None,
        encoder: Optional[Callable[[_np.ndarray], _Features]] = None,
        adapter: Optional[str] = None,
    ) -> None:
        k = globals()["intrinsics"](intrinsics)
        if isinstance(config, _Path):
            config = str(config)
        self._p = _CorePerceiver(k, config, mode, adapter)
        self._prior = prior
        self._encoder = encoder
        self._pool: Optional[_Pool] = None
        self._pending: List[Tuple[int, Any]] = []
        self._lock = _threading.Lock()
        self._result: Optional[Tuple[Map, Dict[str, Any]]] = None

    @property
    def intrinsics(self) -> Dict[str, Any]:
        """The camera: fx, fy, cx, cy, width, height."""
        return self._p.intrinsics

    @property
    def mode(self) -> str:
        """``"rgbd"``, ``"rgb_prior"`` or ``"rgb"``."""
        return self._p.mode

    @property
    def config_toml(self) -> str:
        """The configuration in effect, as TOML (``xgs run --config`` reads it)."""
        return self._p.config_toml

    @property
    def frames(self) -> int:
        """Frames processed so far."""
        return self._p.frames

    def process(
        self,
        rgb: _np.ndarray,
        depth: Optional[_np.ndarray] = None,
        timestamp: Optional[float] = None,
        prior_depth: Optional[_np.ndarray] = None,
        prior_pose: Optional[Any] = None,
        features: Optional[_Features] = None,
        gt_pose: Optional[Any] = None,
    ) -> FrameResult:
        """Tracks one frame and maps it when it becomes a keyframe.

        ``rgb`` (H, W, 3) uint8, or float32 in [0, 1]; ``depth`` (H, W) float32 metres, 0 = no
        measurement (needed in ``"rgbd"`` mode); ``timestamp`` seconds, increasing (default:
        index / 30); ``prior_depth``/``prior_pose`` a VFM's prediction (else the ``prior``
        callback's); ``features`` this frame's semantic input (else the ``encoder``'s, for
        keyframes); ``gt_pose`` a 4×4 ground-truth camera-to-world pose (the first anchors
        the map; all give ATE in the metrics). Returns a :class:`FrameResult` (pose 4×4,
        keyframe, lost, iterations). Bad input raises ``TypeError`` (dtype, rank) or
        ``ValueError`` (shape, NaN, size against the intrinsics) naming the frame.
        """
        if self._result is not None:
            raise ValueError("the Perceiver is finished: process() after finish()")
        if self._prior is not None and prior_depth is None and prior_pose is None:
            t0 = _time.perf_counter()
            got = self._prior(rgb)
            self._p.add_timing("prior_callback", (_time.perf_counter() - t0) * 1e3, 1)
            if not (isinstance(got, tuple) and len(got) == 2):
                raise TypeError("prior callback: must return (depth, pose | None)")
            prior_depth, prior_pose = got
        keep = None
        if self._encoder is not None and features is None:
            keep = _np.array(rgb, copy=True)  # the caller may reuse its buffer
        r = self._p.process(rgb, depth, timestamp, prior_depth, prior_pose, features, gt_pose)
        if keep is not None and r.keyframe:
            if self._pool is None:
                self._pool = _Pool(max_workers=1, thread_name_prefix="xgs-encoder")
            self._pending.append((r.index, self._pool.submit(self._encode, keep)))
        self._deliver(wait=False)
        return r

    def _encode(self, rgb: _np.ndarray) -> Tuple[_Features, float]:
        t0 = _time.perf_counter()
        f = self._encoder(rgb)  # type: ignore[misc]
        return f, (_time.perf_counter() - t0) * 1e3

    def _deliver(self, wait: bool) -> None:
        """Hands finished encoder results to mapping (all of them with ``wait``)."""
        with self._lock:
            still = []
            for index, fut in self._pending:
                if wait or fut.done():
                    feats, ms = fut.result()  # an encoder's exception surfaces here
                    self._p.add_timing("encoder_callback", ms, 1)
                    self._p.add_semantics(index, feats)
                else:
                    still.append((index, fut))
            self._pending = still

    def map(self) -> Optional[Map]:
        """The current map (the newest snapshot tracking uses; geometry only until
        ``finish()``), or ``None`` before the first keyframe is mapped."""
        return self._p.map()

    def finish(self, refine: bool = True) -> Tuple[Map, Dict[str, Any]]:
        """Waits for the encoder and mapping, runs the colour refinement (``refine=False``
        skips it) and returns ``(map, metrics)``: the final :class:`Map` (with semantics when
        they ran) and a dict of metrics (frames, keyframes, lost_frames, fps, ate_rmse_m when
        ground-truth poses were given, timings_ms with the callbacks' cost, trajectory as
        4×4 poses and timestamps). Later calls return the same."""
        if self._result is None:
            self._deliver(wait=True)
            if self._pool is not None:
                self._pool.shutdown()
            self._result = self._p.finish(refine)
        return self._result

    def save(self, out: Union[str, "_os.PathLike[str]"], force: bool = False,
             compact_ply: bool = False) -> Dict[str, Any]:
        """Finishes (if needed) and writes what ``xgs run`` writes into ``out``: trajectory.txt,
        keyframes.txt, map/, metrics.json (keyframe and held-out PSNR/SSIM, ATE with ground
        truth), renders/, report.html. ``out`` must be new or empty unless ``force``. Returns
        the metrics written."""
        self.finish()
        _outdir.prepare(out, force=force)
        return self._p.save(str(out), compact_ply)

    def __repr__(self) -> str:
        k = self.intrinsics
        return f"Perceiver({k['width']}×{k['height']}, mode {self.mode}, {self.frames} frames)"


#: The keyword arguments of :func:`run` besides ``config``, as ``xgs run``'s flags.
RUN_OPTIONS = (
    "mode", "max_frames", "stride", "sequential", "refine", "downscale", "prior_dir",
    "simulate_prior", "prior_scale", "prior_noise", "semantic_dir", "no_semantics",
    "compact_ply", "adapter", "progress", "command_line",
)


def run(
    seq: Union[None, str, "_os.PathLike[str]"],
    out: Union[str, "_os.PathLike[str]"] = "xgs-run",
    config: Union[None, Dict[str, Any], str, "_os.PathLike[str]"] = None,
    force: bool = False,
    resume: bool = False,
    **overrides: Any,
) -> Dict[str, Any]:
    """``xgs run`` from Python: the Perceiver over the sequence folder (or .mcap) ``seq`` — the
    built-in synthetic scene, rendered into ``out/synthetic-input``, when ``None`` — with the
    same outputs in ``out``. ``out`` must be new or empty unless ``force`` (which removes
    only what xgs writes) or ``resume`` (continue from ``out/checkpoint``).

    ``overrides`` are ``xgs run``'s flags by name: ``mode``, ``max_frames``, ``stride``,
    ``sequential``, ``refine``, ``downscale``, ``prior_dir``, ``simulate_prior``,
    ``prior_scale``, ``prior_noise``, ``semantic_dir``, ``no_semantics``, ``compact_ply``,
    ``adapter``; and ``progress=callable(dict)`` per frame. Returns metrics.json as a dict.
    The first Ctrl-C stops after the current frame, writes a checkpoint and the partial
    outputs, then raises ``KeyboardInterrupt`` (resume with ``resume=True``).
    """
    unknown = sorted(set(overrides) - set(RUN_OPTIONS))
    if unknown:
        raise TypeError(f"run(): unknown option(s) {', '.join(unknown)}; known: {', '.join(RUN_OPTIONS)}")
    if isinstance(config, _Path):
        config = str(config)
    return _core_run(None if seq is None else str(seq), str(out), config=config, force=force,
                     resume=resume, **overrides)


class View:
    """The splat viewer of a map as one self-contained page (no server, nothing fetched):
    shown inline by Jupyter, written out by :meth:`save`; :attr:`html` is the page."""

    def __init__(self, html: str) -> None:
        self.html = html

    def save(self, path: Union[str, _os.PathLike]) -> _Path:
        """Writes the page (to a temporary name, then renamed); returns the path."""
        p = _Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_text(self.html, encoding="utf-8")
        _os.replace(tmp, p)
        return p

    def _repr_html_(self) -> str:
        # An iframe keeps the viewer's page (its script, styles and full-window layout) apart
        # from the notebook's.
        import html as _html

        return (
            '<iframe style="width:100%;height:540px;border:0" srcdoc="'
            + _html.escape(self.html, quote=True)
            + '"></iframe>'
        )


def view(map_or_path: Union["Map", str, _os.PathLike], max_gaussians: int = 500_000) -> View:
    """The splat viewer (as ``xgs view`` and the report show it) of a :class:`Map`, or of a
    run folder, map folder or 3DGS PLY file (then with the run's trajectory and keyframes):
    ``xgs.view(m)`` as the last line of a notebook cell draws it; ``xgs.view(m).save("m.html")``
    writes a page to open anywhere. At most ``max_gaussians`` Gaussians (those of largest
    opacity × size²). Raises XgsError (or FileNotFoundError) for a path it cannot read."""
    if isinstance(map_or_path, Map):
        return View(map_or_path.viewer_page(max_gaussians))
    return View(_viewer_page(_os.fspath(map_or_path), max_gaussians))
