"""xgs: perceive and think through 3D Gaussian Splatting.

The compiled core (``xgs._xgs``, Rust + WGSL on wgpu; the shaders are compiled into it) holds
the map, the renderer and the Thinker's kernels. This package re-exports it and adds the
encoders and VLM adapters of :mod:`xgs.thinker`, which run in Python.

Quick start::

    import numpy as np, xgs
    m = xgs.Map.load("out/map")
    cam = xgs.Camera.look_at(eye=[0, -2, 1], target=[0, 0, 0.5], width=320, height=240, fx=250)
    img = m.render(cam)["rgb"]            # (240, 320, 3) float32
"""

from ._xgs import Camera, Map, XgsError, adapter, version

__version__ = version()
__all__ = ["Camera", "Map", "XgsError", "adapter", "version", "__version__"]
