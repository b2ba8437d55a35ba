"""The ``--out`` folder policy of ``xgs run``, for :func:`xgs.run` and :meth:`xgs.Perceiver.save`:
a folder holding an earlier run is refused unless ``force`` (which removes only what xgs
writes there) or ``resume``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

#: Where ``xgs run`` renders the built-in scene when no sequence is given (kept by ``force``).
SYNTHETIC_INPUT = "synthetic-input"
#: Everything a run writes into its output folder; ``force`` removes these and nothing else.
WRITTEN = (
    "trajectory.txt",
    "keyframes.txt",
    "metrics.json",
    "report.html",
    "map",
    "renders",
    "checkpoint",
)


def prepare(out: "os.PathLike[str] | str", force: bool = False, resume: bool = False) -> Path:
    """Checks (and creates) the output folder; with ``force``, removes an earlier run's
    outputs. Raises ``ValueError`` for a folder that is in use, ``FileExistsError`` for a file
    in the way, ``FileNotFoundError`` for ``resume`` without a checkpoint."""
    if force and resume:
        raise ValueError("force and resume exclude each other")
    out = Path(out)
    for a in [out, *out.parents]:
        if a.exists() and not a.is_dir():
            raise FileExistsError(f"output folder {out}: {a} is a file, not a folder")
    if resume:
        if not (out / "checkpoint").is_dir():
            raise FileNotFoundError(
                f"resume: there is no checkpoint to resume in {out} (no {out / 'checkpoint'} "
                "folder); run without resume to start afresh"
            )
        return out
    out.mkdir(parents=True, exist_ok=True)
    entries = sorted(e for e in os.listdir(out) if e != SYNTHETIC_INPUT)
    if entries:
        if not force:
            shown = ", ".join(entries[:4]) + (", …" if len(entries) > 4 else "")
            raise ValueError(
                f"output folder {out} is not empty ({shown}): pass force=True to replace an "
                "earlier run's outputs there, resume=True to continue a stopped run, or choose "
                "another folder"
            )
        for name in WRITTEN:
            p = out / name
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    return out


def complete(out: "os.PathLike[str] | str") -> bool:
    """Whether ``out`` holds a finished run: metrics.json (not partial), trajectory.txt and
    map/map.json written, no checkpoint left."""
    import json

    out = Path(out)
    try:
        m = json.loads((out / "metrics.json").read_text())
    except (OSError, ValueError):
        return False
    return (
        not m.get("partial", False)
        and (out / "trajectory.txt").is_file()
        and (out / "map" / "map.json").is_file()
        and not (out / "checkpoint").exists()
    )
