"""xgs.Map: arrays in and out, save/load, decoding, rendering, and bad input raising."""

import json

import numpy as np
import pytest

import xgs
from conftest import random_map, softmax


def test_arrays_round_trip(small_map):
    m, (pos, scales, rot, op, col, z, e) = small_map
    assert len(m) == 40 and m.codewords == 8 and m.dim == 16 and m.encoder == "test"
    np.testing.assert_array_equal(m.positions, pos)
    np.testing.assert_allclose(m.scales, scales, rtol=1e-5)
    np.testing.assert_array_equal(m.rotations, rot)
    np.testing.assert_allclose(m.opacities, op, rtol=1e-5)
    np.testing.assert_allclose(m.colours, col, atol=1e-6)
    np.testing.assert_array_equal(m.logits, z)
    np.testing.assert_array_equal(m.codebook, e)
    assert m.sh.shape == (40, 1, 3)
    for a in (m.positions, m.logits, m.codebook):
        assert a.dtype == np.float32


def test_save_load_round_trip(tmp_path, small_map):
    m, _ = small_map
    m.save(tmp_path / "map")
    assert sorted(p.name for p in (tmp_path / "map").iterdir()) == [
        "codebook.npy",
        "map.json",
        "map.ply",
    ]
    back = xgs.Map.load(str(tmp_path / "map"))
    for name in ("positions", "scales", "opacities", "colours", "logits", "codebook"):
        np.testing.assert_allclose(getattr(back, name), getattr(m, name), rtol=1e-6, atol=1e-7)
    # map.ply stores unit quaternions (the Inria layout's convention): the file normalises them.
    unit = m.rotations / np.linalg.norm(m.rotations, axis=1, keepdims=True)
    np.testing.assert_allclose(back.rotations, unit, rtol=1e-6, atol=1e-6)
    assert back.encoder == "test"


def test_colour_only_map(tmp_path):
    m, _ = random_map(semantic=False)
    assert m.codewords == 0 and m.dim == 0 and m.encoder is None
    with pytest.raises(ValueError, match="no semantics"):
        m.logits
    with pytest.raises(ValueError, match="no semantics"):
        m.decode_features()
    m.save(tmp_path / "m")
    assert len(xgs.Map.load(tmp_path / "m")) == 40


def test_decode_features_is_codebook_mixture(small_map):
    m, (*_, z, e) = small_map
    want = softmax(z.astype(np.float64)) @ e.astype(np.float64)
    np.testing.assert_allclose(m.codebook_weights(), softmax(z.astype(np.float64)), atol=1e-6)
    np.testing.assert_allclose(m.decode_features(), want, rtol=1e-5, atol=1e-5)
    n = m.decode_features(normalize=True)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)


def one_gaussian_map(colour, z, e, depth=3.0):
    return xgs.Map.from_arrays(
        np.array([[0.0, 0.0, depth]], np.float32),
        np.full((1, 3), 1.0, np.float32),
        np.array([[1.0, 0, 0, 0]], np.float32),
        np.array([0.99], np.float32),
        np.array([colour], np.float32),
        np.array([z], np.float32),
        e,
    )


def test_render_one_gaussian():
    e = np.random.default_rng(1).normal(size=(4, 6)).astype(np.float32)
    z = [2.0, -1.0, 0.5, 0.0]
    m = one_gaussian_map([0.9, 0.2, 0.4], z, e)
    cam = xgs.Camera(32, 24, 30.0, 30.0, 16.0, 12.0)
    r = m.render(cam, decode=True)
    assert r["rgb"].shape == (24, 32, 3) and r["depth"].shape == (24, 32)
    assert r["weights"].shape == (24, 32, 4) and r["features"].shape == (24, 32, 6)
    c = (12, 16)
    a = r["alpha"][c]
    assert a > 0.95
    np.testing.assert_allclose(r["rgb"][c], a * np.array([0.9, 0.2, 0.4]), atol=2e-3)
    np.testing.assert_allclose(r["depth"][c], 3.0, rtol=1e-3)
    np.testing.assert_allclose(r["weights"][c], a * softmax(np.array(z)), atol=1e-4)
    np.testing.assert_allclose(r["features"], r["weights"] @ e, atol=1e-4)


def test_camera_look_at_sees_the_target():
    m, _ = random_map(semantic=False)
    cam = xgs.Camera.look_at([0.0, -3.0, 3.0], [0.0, 0.0, 3.0], 40, 30, 20.0)
    assert m.render(cam)["alpha"].max() > 0.5
    w2c = np.array(cam.world_to_camera)
    p = w2c @ np.array([0.0, 0.0, 3.0, 1.0])
    np.testing.assert_allclose(p[:2], 0.0, atol=1e-5)
    assert p[2] > 0


def test_look_at_straight_up_raises():
    with pytest.raises(ValueError, match="look_at"):
        xgs.Camera.look_at([0.0, 0.0, 0.0], [0.0, 0.0, 3.0], 40, 30, 20.0)


def test_bad_path_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="map.json"):
        xgs.Map.load(tmp_path / "nowhere")


def test_corrupt_manifest_raises(tmp_path, small_map):
    m, _ = small_map
    m.save(tmp_path / "m")
    (tmp_path / "m" / "map.json").write_text("{ not json")
    with pytest.raises(xgs.XgsError, match="corrupt"):
        xgs.Map.load(tmp_path / "m")
    man = {"format_version": 99}
    (tmp_path / "m" / "map.json").write_text(json.dumps(man))
    with pytest.raises(xgs.XgsError, match="format_version 99"):
        xgs.Map.load(tmp_path / "m")


def test_truncated_ply_raises(tmp_path, small_map):
    m, _ = small_map
    m.save(tmp_path / "m")
    ply = tmp_path / "m" / "map.ply"
    ply.write_bytes(ply.read_bytes()[:-100])
    with pytest.raises(xgs.XgsError, match="map.ply"):
        xgs.Map.load(tmp_path / "m")


def test_bad_arrays_raise(small_map):
    _, (pos, scales, rot, op, col, z, e) = small_map
    with pytest.raises(TypeError):
        xgs.Map.from_arrays(pos.astype(np.float64), scales, rot, op, col)
    with pytest.raises(TypeError):
        xgs.Map.from_arrays(pos[:, 0], scales, rot, op, col)
    with pytest.raises(ValueError, match=r"positions: shape \(40, 2\)"):
        xgs.Map.from_arrays(pos[:, :2], scales, rot, op, col)
    with pytest.raises(ValueError, match="scales: shape"):
        xgs.Map.from_arrays(pos, scales[:5], rot, op, col)
    bad = pos.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="positions: non-finite value NaN at row 7"):
        xgs.Map.from_arrays(bad, scales, rot, op, col)
    with pytest.raises(ValueError, match="scales"):
        xgs.Map.from_arrays(pos, -scales, rot, op, col)
    with pytest.raises(ValueError, match="opacities"):
        xgs.Map.from_arrays(pos, scales, rot, op * 2, col)
    with pytest.raises(ValueError, match="zero quaternion"):
        xgs.Map.from_arrays(pos, scales, np.zeros_like(rot), op, col)
    with pytest.raises(ValueError, match="together"):
        xgs.Map.from_arrays(pos, scales, rot, op, col, logits=z)
    with pytest.raises(ValueError, match="codebook: shape"):
        xgs.Map.from_arrays(pos, scales, rot, op, col, z, e[:3])
    zn = z.copy()
    zn[3, 3] = np.inf
    with pytest.raises(ValueError, match="logits: non-finite"):
        xgs.Map.from_arrays(pos, scales, rot, op, col, zn, e)


def test_bad_cameras_raise():
    with pytest.raises(ValueError, match="size"):
        xgs.Camera(0, 10, 10.0, 10.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="non-finite"):
        xgs.Camera(10, 10, float("nan"), 10.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="rotation"):
        xgs.Camera(10, 10, 10.0, 10.0, 5.0, 5.0, world_to_camera=np.diag([2.0, 1, 1, 1]))


def test_errors_are_exceptions_not_panics():
    # pyo3 turns a Rust panic into PanicException, a BaseException: ours must be Exceptions.
    assert issubclass(xgs.XgsError, Exception)


def test_adapter_is_named():
    assert len(xgs.adapter()) > 0
    assert xgs.__version__ == xgs.version()


def test_view_is_a_self_contained_viewer_page(tmp_path, small_map):
    m, _ = small_map
    v = xgs.view(m)
    assert "XGSViewer.embedded" in v.html and "Content-Security-Policy" in v.html
    assert "<iframe" in v._repr_html_()
    m.save(tmp_path / "m")
    page = xgs.view(tmp_path / "m", max_gaussians=5).save(tmp_path / "m.html")
    text = page.read_text()
    assert '"gaussians":5' in text
    with pytest.raises((xgs.XgsError, FileNotFoundError)):
        xgs.view(tmp_path / "nothing-here")
