"""Relevance, relevance images and entropy tokens from Python against NumPy references, and
the encoders of xgs.thinker."""

import numpy as np
import pytest

import xgs
from conftest import random_map, softmax


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def relevance_ref(z, e, pos, neg, tau=10.0, eps=1e-6):
    f = softmax(z.astype(np.float64)) @ e.astype(np.float64)
    f = f / (np.linalg.norm(f, axis=1, keepdims=True) + eps)
    a = f @ unit(pos)
    b = f @ unit(neg).T
    return (1.0 / (1.0 + np.exp(tau * (b - a[:, None])))).min(axis=1)


@pytest.fixture
def prompt():
    rng = np.random.default_rng(5)
    return rng.normal(size=16).astype(np.float32), rng.normal(size=(4, 16)).astype(np.float32)


def test_relevance_matches_numpy(small_map, prompt):
    m, (*_, z, e) = small_map
    pos = e[2] + 0.05  # the prompt is codeword 2
    neg = prompt[1]
    r = m.relevance(pos.astype(np.float32), neg)
    assert r.shape == (40,) and r.dtype == np.float32
    np.testing.assert_allclose(r, relevance_ref(z, e, pos, neg), atol=1e-4)
    assert ((r >= 0) & (r <= 1)).all()


def threshold_ref(z, e, pos, neg, tau=10.0, same=0.9):
    """Midway between the best live codeword's margin over the negatives and its rival's (the
    best codeword below cosine 0.9 from it; 0 when none), as a relevance, at least 0.5."""
    zs = z.astype(np.float64)
    rows = zs[zs.max(1) > zs.min(1)]
    live = np.unique(np.argmax(rows, axis=1))
    c = unit(e.astype(np.float64)[live])
    margin = ((c @ unit(pos))[:, None] - c @ unit(neg).T).min(axis=1)
    b = np.argmax(margin)
    rival = margin[c @ c[b] < same]
    m = 0.5 * (margin[b] + (rival.max() if rival.size else 0.0))
    return max(0.5, 1.0 / (1.0 + np.exp(-tau * m)))


def test_threshold_matches_numpy(small_map, prompt):
    m, (*_, z, e) = small_map
    neg = prompt[1]
    for pos in (e[2] + 0.05, prompt[0], -e[2]):
        t = m.threshold(pos.astype(np.float32), neg)
        assert isinstance(t, float) and 0.5 <= t < 1.0
        assert t == pytest.approx(threshold_ref(z, e, pos, neg), abs=1e-6)
    # The prompt's own codeword clears its threshold; the mask is relevance > threshold.
    pos = (e[2] + 0.05).astype(np.float32)
    r = m.relevance(pos, neg)
    assert (r > m.threshold(pos, neg)).any()


def test_relevance_image(small_map, prompt):
    m, _ = small_map
    cam = xgs.Camera(32, 24, 20.0, 20.0, 16.0, 12.0)
    out = m.relevance_image(cam, *prompt)
    assert out["relevance"].shape == (24, 32) and out["rgb"].shape == (24, 32, 3)
    uncovered = m.render(cam)["weights"].sum(-1) < 0.5
    assert (out["relevance"][uncovered] == 0).all()
    assert (out["relevance"][~uncovered] > 0).any()


def test_entropy_tokens_match_numpy(small_map):
    m, (pos, *_, z, e) = small_map
    t = m.entropy_tokens(10)
    p = softmax(z.astype(np.float64))
    h = -(p * np.log(p)).sum(1)
    order = np.argsort(-h, kind="stable")[:10]
    np.testing.assert_array_equal(t["indices"], order)
    np.testing.assert_allclose(t["entropy"], h[order], atol=1e-5)
    np.testing.assert_array_equal(t["positions"], pos[order])
    np.testing.assert_allclose(t["features"], (p @ e)[order], atol=1e-5)
    assert t["indices"].dtype == np.uint32
    with pytest.raises(ValueError, match="M = 41"):
        m.entropy_tokens(41)


def test_relevance_bad_inputs_raise(small_map, prompt):
    m, _ = small_map
    pos, neg = prompt
    bad = pos.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="embedding: non-finite"):
        m.relevance(bad, neg)
    with pytest.raises(ValueError, match="embedding: length 15"):
        m.relevance(pos[:15], neg)
    with pytest.raises(ValueError, match="negatives: shape"):
        m.relevance(pos, neg[:, :8])
    with pytest.raises(TypeError):
        m.relevance(pos.astype(np.float64), neg)
    with pytest.raises(ValueError, match="zero"):
        m.relevance(np.zeros(16, np.float32), neg)
    plain, _ = random_map(semantic=False)
    with pytest.raises(ValueError, match="no semantics"):
        plain.relevance(pos, neg)


def test_minilm_text_embeddings():
    from xgs.thinker import MiniLMText, canonical_negatives

    enc = MiniLMText()
    e = enc(["a chair", "a wooden chair", "the ocean at night"])
    assert e.shape == (3, 384) and e.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    assert e[0] @ e[1] > e[0] @ e[2] + 0.2  # related phrases are closer
    np.testing.assert_allclose(enc("a chair"), e[0], atol=1e-6)
    neg = canonical_negatives(enc)
    assert neg.shape == (4, 384)
    with pytest.raises(ValueError):
        enc([])


def test_minilm_missing_folder_raises(tmp_path):
    from xgs.thinker import MiniLMText

    with pytest.raises(FileNotFoundError, match="config.json"):
        MiniLMText(tmp_path)


def test_negatives_command_writes_the_map_folder(tmp_path):
    import subprocess
    import sys

    from xgs.thinker import CANONICAL_NEGATIVES, MiniLMText

    m, _ = random_map(d=384)
    m.save(tmp_path / "map")
    r = subprocess.run(
        [sys.executable, "-m", "xgs.thinker", "negatives", str(tmp_path / "map")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    neg = np.load(tmp_path / "map" / "negatives.npy")
    assert neg.shape == (4, 384) and neg.dtype == np.float32
    np.testing.assert_allclose(neg, MiniLMText()(list(CANONICAL_NEGATIVES)), atol=1e-5)
    # A map of another dimension is refused, naming both.
    small, _ = random_map(d=16)
    small.save(tmp_path / "small")
    r = subprocess.run(
        [sys.executable, "-m", "xgs.thinker", "negatives", str(tmp_path / "small")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1 and "16-dimensional" in r.stderr and "384" in r.stderr, r.stderr
    assert not (tmp_path / "small" / "negatives.npy").exists()
