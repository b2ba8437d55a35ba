//! Map files: the standard 3DGS PLY, its semantic extension and the `map.json` manifest.
