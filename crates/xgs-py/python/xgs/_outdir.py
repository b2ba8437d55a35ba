"""The ``--out`` folder policy of ``xgs run``, for :func:`xgs.run`, :meth:`xgs.Perceiver.save`
and :mod:`xgs.batch`: the Rust one (``xgs_core::runs::outdir``), so both front ends share it.
A folder holding an earlier run is refused unless ``force`` (which removes only what xgs
writes there) or ``resume``."""

from __future__ import annotations

import os
from pathlib import Path

from ._xgs import prepare_out as _prepare_out
from ._xgs import run_complete as _run_complete


def prepare(out: "os.PathLike[str] | str", force: bool = False, resume: bool = False) -> Path:
    """Checks (and creates) the output folder; with ``force``, removes an earlier run's
    outputs. Raises ``ValueError`` for a folder that is in use, ``FileExistsError`` for a file
    in the way, ``FileNotFoundError`` for ``resume`` without a checkpoint."""
    _prepare_out(str(out), force, resume)
    return Path(out)


def complete(out: "os.PathLike[str] | str") -> bool:
    """Whether ``out`` holds a finished run: metrics.json (not partial), trajectory.txt and
    map/map.json written, no checkpoint left."""
    return _run_complete(str(out))
