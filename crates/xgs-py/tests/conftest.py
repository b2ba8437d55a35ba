import os

# Two runs of the same sequence differ on multi-threaded lavapipe: its threads add the backward
# passes' float atomics in whatever order they finish, and the tracker's Adam steps (whose step
# length does not shrink with the gradient) carry those last bits to millimetres. One lavapipe
# thread makes every run bit-identical, so tests that compare two runs can compare exactly. Set
# before xgs creates its first device (lavapipe reads it then); other drivers ignore it.
os.environ.setdefault("LP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import xgs  # noqa: E402


def deterministic_adapter():
    """Whether two identical runs are bit-identical here: lavapipe on one thread."""
    return "llvmpipe" in xgs.adapter() and os.environ.get("LP_NUM_THREADS") == "1"


def random_map(n=40, l=8, d=16, seed=0, semantic=True):
    """A small random map (a cloud in front of the origin camera, z in [2, 4])."""
    rng = np.random.default_rng(seed)
    pos = np.stack(
        [rng.uniform(-1, 1, n), rng.uniform(-0.8, 0.8, n), rng.uniform(2, 4, n)], axis=1
    ).astype(np.float32)
    scales = rng.uniform(0.05, 0.2, (n, 3)).astype(np.float32)
    rot = rng.normal(size=(n, 4)).astype(np.float32)
    op = rng.uniform(0.3, 0.95, n).astype(np.float32)
    col = rng.uniform(0, 1, (n, 3)).astype(np.float32)
    if not semantic:
        return xgs.Map.from_arrays(pos, scales, rot, op, col), (pos, scales, rot, op, col)
    z = rng.normal(scale=2.0, size=(n, l)).astype(np.float32)
    e = rng.normal(size=(l, d)).astype(np.float32)
    m = xgs.Map.from_arrays(pos, scales, rot, op, col, z, e, encoder="test")
    return m, (pos, scales, rot, op, col, z, e)


def softmax(z):
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


@pytest.fixture
def small_map():
    return random_map()


#: A configuration small enough for lavapipe on 2 cores: few iterations, no refinement, no
#: checkpoints, sequential mapping (deterministic order), no semantics unless a test asks.
TINY = {
    "parallel": False,
    "color_refinement_iterations": 0,
    "tracking": {"iterations": 20},
    "mapping": {"iterations": 10, "initial_iterations": 40, "semantic_iterations": 5},
    "output": {"checkpoint_every": 0, "renders": 1},
    "semantic": {"enabled": False},
}

TINY_TOML = """parallel = false
color_refinement_iterations = 0
[tracking]
iterations = 20
[mapping]
iterations = 10
initial_iterations = 40
semantic_iterations = 5
[output]
checkpoint_every = 0
renders = 1
[semantic]
enabled = false
"""


@pytest.fixture(scope="session")
def tiny_seq(tmp_path_factory):
    """The synthetic room, 48×36, TUM layout (RGB, depth, ground truth, regions); 24 frames
    along its 50° arc (small steps: tracking converges), of which the tests use the first
    :data:`FRAMES`."""
    d = tmp_path_factory.mktemp("tiny") / "room"
    xgs.synth(str(d), width=48, height=36, frames=24)
    return d


#: Frames of the tiny sequence the tests process.
FRAMES = 4


def frames_of(seq, max_frames=FRAMES, **kw):
    return list(xgs.open(str(seq), max_frames=max_frames, **kw))
