"""Many sequences on Ray: :func:`run_many` runs each sequence as a Ray task (one GPU per task
where the cluster has GPUs, else one CPU), skips sequences whose outputs are complete (so a
second call resumes a batch), reports a failed sequence with its error while the others
finish, and writes one table of every sequence's metrics (``runs.csv`` + ``runs.json``).

Ray is an optional extra: ``pip install xgs[ray]``. Point it at an existing cluster with
``address="ray://head:10001"`` (Ray Client) or ``address="auto"`` on a cluster node; without
``address`` (and without ``RAY_ADDRESS``), a local Ray instance is started.

Each task opens the GPU Ray assigned it: Ray sets ``CUDA_VISIBLE_DEVICES``, which Vulkan
ignores, so the task maps Ray's GPU id to an adapter index (:func:`adapter_for`) and passes
it as ``XGS_ADAPTER=#N`` (the N-th of the host's GPUs in PCI bus order).
"""

from __future__ import annotations

import csv
import json
import os
import time
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Union

from . import _outdir

_PathLike = Union[str, "os.PathLike[str]"]

#: Columns of the table, in order (metrics.json's keys; ``status``/``error`` come from here).
COLUMNS = (
    "name", "sequence", "status", "error", "frames", "keyframes", "gaussians", "lost",
    "ate_rmse_m", "psnr", "ssim", "fps", "seconds", "out",
)


def adapter_for(gpu_ids: Sequence[Any], cuda_visible: Optional[str] = None) -> Optional[str]:
    """The ``XGS_ADAPTER`` value (``"#N"``) for the first GPU a scheduler assigned.

    ``gpu_ids`` are Ray's (``ray.get_gpu_ids()``: indices into the node's GPUs, as ints or
    strings); when empty, ``cuda_visible`` (``CUDA_VISIBLE_DEVICES``) is read instead. Returns
    ``None`` without an assignment (the default adapter is used). Indices are physical GPU
    indices, which xgs maps to the N-th GPU in PCI bus order (nvidia-smi's order; set
    ``CUDA_DEVICE_ORDER=PCI_BUS_ID`` for CUDA to agree). A UUID (``GPU-…``) or MIG id cannot be
    mapped and raises ``ValueError``.
    """
    ids = [str(i).strip() for i in gpu_ids if str(i).strip() != ""]
    if not ids and cuda_visible is not None:
        ids = [s.strip() for s in cuda_visible.split(",") if s.strip() != ""]
    if not ids:
        return None
    first = ids[0]
    if first == "-1" or first.lower() == "nodevfiles":
        return None
    if not first.isdigit():
        raise ValueError(
            f"GPU id {first!r} is not an index (a UUID or MIG id?): set XGS_ADAPTER by hand "
            "(a name substring or #N)"
        )
    return f"#{int(first)}"


def _name(seq: Path, used: Dict[str, int]) -> str:
    base = seq.stem if seq.suffix == ".mcap" else seq.name
    base = base or "sequence"
    n = used.get(base, 0)
    used[base] = n + 1
    return base if n == 0 else f"{base}-{n + 1}"


def _row(name: str, seq: Path, out: Path, status: str, error: str, m: Dict[str, Any],
         seconds: Optional[float]) -> Dict[str, Any]:
    return {
        "name": name,
        "sequence": str(seq),
        "status": status,
        "error": error,
        "frames": m.get("frames"),
        "keyframes": m.get("keyframes"),
        "gaussians": m.get("gaussians"),
        "lost": len(m.get("lost_frames", []) or []) if m else None,
        "ate_rmse_m": m.get("ate_rmse_m"),
        "psnr": m.get("psnr"),
        "ssim": m.get("ssim"),
        "fps": m.get("fps"),
        "seconds": seconds,
        "out": str(out),
    }


def _run_one(seq: str, out: str, config: Any, overrides: Dict[str, Any]) -> Dict[str, Any]:
    """One sequence, inside a Ray task (or in-process): returns metrics, or raises."""
    try:
        import ray

        ids = ray.get_gpu_ids() if ray.is_initialized() else []
    except Exception:  # not in a Ray worker
        ids = []
    adapter = overrides.pop("adapter", None) or adapter_for(ids, os.environ.get("CUDA_VISIBLE_DEVICES") if ids else None)
    if adapter is not None:
        os.environ["XGS_ADAPTER"] = adapter
    import xgs

    # A run stopped half-way (a killed worker) resumes; a complete one is never run again.
    resume = (Path(out) / "checkpoint").is_dir()
    return xgs.run(seq, out, config=config, force=not resume, resume=resume, **overrides)


def run_many(
    sequences: Iterable[_PathLike],
    out_root: _PathLike,
    config: Union[None, Dict[str, Any], _PathLike] = None,
    address: Optional[str] = None,
    gpus_per_task: Optional[float] = None,
    **overrides: Any,
) -> List[Dict[str, Any]]:
    """Runs every sequence (a folder or .mcap) as a Ray task into ``out_root/<name>/`` and
    writes ``out_root/runs.csv`` and ``out_root/runs.json``: one row per sequence (status
    ``done``, ``skipped`` — outputs already complete —, or ``failed`` with the error), in the
    order given. Returns the rows.

    ``config`` and ``overrides`` (``xgs run``'s options, e.g. ``max_frames=100``,
    ``sequential=True``) apply to every run. ``address``: a Ray cluster (``"auto"``,
    ``"ray://host:10001"``); default: ``RAY_ADDRESS`` or a local instance. A Ray already
    initialised by the caller is used as it is. ``gpus_per_task``: default 1 when the cluster
    has GPUs, else 0 (each task then takes one CPU).
    """
    import ray  # the optional extra: pip install xgs[ray]

    seqs = [Path(s) for s in sequences]
    root = Path(out_root)
    root.mkdir(parents=True, exist_ok=True)
    if isinstance(config, os.PathLike):
        config = str(config)
    if config is not None and not isinstance(config, dict):
        config = str(Path(config).resolve())
    if not ray.is_initialized():
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    if gpus_per_task is None:
        gpus_per_task = 1 if ray.cluster_resources().get("GPU", 0) >= 1 else 0
    resources: Dict[str, Any] = {"num_gpus": gpus_per_task}
    if not gpus_per_task:
        resources["num_cpus"] = 1
    # One task per worker process: a fresh GPU context on the GPU Ray assigned.
    task = ray.remote(max_calls=1, max_retries=0, **resources)(_run_one)

    used: Dict[str, int] = {}
    plan = []
    for s in seqs:
        name = _name(s, used)
        plan.append((name, s, root / name))
    rows: Dict[str, Dict[str, Any]] = {}
    refs = {}
    started = {}
    for name, s, out in plan:
        if _outdir.complete(out):
            m = json.loads((out / "metrics.json").read_text())
            rows[name] = _row(name, s, out, "skipped", "", m, None)
            continue
        if not s.exists():
            rows[name] = _row(name, s, out, "failed", f"sequence {s} not found", {}, None)
            continue
        started[name] = time.monotonic()
        refs[name] = task.remote(str(s.resolve()), str(out.resolve()), config, dict(overrides))
    pending = {ref: name for name, ref in refs.items()}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            name = pending.pop(ref)
            _, s, out = next(p for p in plan if p[0] == name)
            secs = time.monotonic() - started[name]
            try:
                m = ray.get(ref)
                rows[name] = _row(name, s, out, "done", "", m, secs)
            except Exception as e:  # the task's error, with the Rust message
                cause = getattr(e, "cause", None) or e
                msg = f"{type(cause).__name__}: {cause}".strip()
                # Ray prefixes a traceback; the last line is the error itself.
                lines = [ln for ln in msg.splitlines() if ln.strip()]
                rows[name] = _row(name, s, out, "failed", lines[-1] if lines else repr(e), {}, secs)
    table = [rows[name] for name, _, _ in plan]
    write_table(table, root)
    return table


def write_table(rows: List[Dict[str, Any]], root: _PathLike) -> None:
    """``root/runs.csv`` (one row per sequence, :data:`COLUMNS`) and ``root/runs.json``."""
    root = Path(root)
    tmp = root / "runs.csv.tmp"
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(COLUMNS))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in COLUMNS})
    tmp.replace(root / "runs.csv")
    tmpj = root / "runs.json.tmp"
    tmpj.write_text(json.dumps(rows, indent=2))
    tmpj.replace(root / "runs.json")


__all__ = ["COLUMNS", "adapter_for", "run_many", "write_table"]
