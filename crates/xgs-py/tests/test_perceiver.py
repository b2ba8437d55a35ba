"""xgs.Perceiver from NumPy: the same trajectory as `xgs run`, input checks, map snapshots,
the prior and encoder callbacks, Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import xgs
from conftest import FRAMES, TINY, TINY_TOML, deterministic_adapter, frames_of


def read_tum(path):
    rows = [l.split() for l in open(path) if l.strip() and not l.startswith("#")]
    return np.array([[float(v) for v in r] for r in rows])


def test_python_loop_matches_xgs_run(tiny_seq, tmp_path):
    # `python -m xgs run` is `xgs run`'s core (perceiver::run::run) behind the same flags.
    cfg = tmp_path / "tiny.toml"
    cfg.write_text(TINY_TOML)
    out_cli = tmp_path / "cli"
    r = subprocess.run(
        [sys.executable, "-m", "xgs", "run", str(tiny_seq), "--out", str(out_cli),
         "--config", str(cfg), "--max-frames", str(FRAMES), "--quiet"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    assert "4 frames" in r.stdout
    cli = json.loads((out_cli / "metrics.json").read_text())

    seq = xgs.open(str(tiny_seq), max_frames=FRAMES)
    p = xgs.Perceiver(seq.intrinsics, config=TINY)
    assert p.map() is None
    results = []
    for f in seq:
        results.append(p.process(f["rgb"], f["depth"], timestamp=f["timestamp"],
                                 gt_pose=f["gt_pose"]))
        snap = p.map()
        assert isinstance(snap, xgs.Map) and len(snap) > 0
    assert results[0].keyframe and results[0].iterations == 0
    assert all(r.iterations > 0 for r in results[1:])
    m, metrics = p.finish()
    assert len(m) > 0 and metrics["frames"] == FRAMES
    assert metrics["ate_rmse_m"] < 0.05, metrics["ate_rmse_m"]
    ours = np.array(metrics["trajectory"])[:, :3, 3]
    theirs = read_tum(out_cli / "trajectory.txt")[:, 1:4]
    # The same code behind two front doors: on a deterministic adapter the two runs are the same
    # run (what is left is trajectory.txt's printed digits). Elsewhere float atomics let them
    # drift apart: the bounds are 3x the largest difference of 20 pairs of runs on multi-threaded
    # lavapipe (ATE 0.64 mm, positions 3.3 mm; docs/development.md, "Run-to-run spread").
    ate_tol, pos_tol = (1e-6, 1e-6) if deterministic_adapter() else (2e-3, 1e-2)
    ate_diff = abs(metrics["ate_rmse_m"] - cli["ate_rmse_m"])
    pos_diff = np.abs(ours - theirs).max()
    print(f"metric: test_python_loop_matches_xgs_run/ate_diff_m = {ate_diff}")
    print(f"metric: test_python_loop_matches_xgs_run/position_diff_m = {pos_diff}")
    assert ate_diff < ate_tol, (metrics["ate_rmse_m"], cli["ate_rmse_m"])
    assert pos_diff < pos_tol, pos_diff
    np.testing.assert_allclose(np.array(results[-1].pose), np.array(metrics["trajectory"][-1]))

    # save() writes what `xgs run` writes.
    out = tmp_path / "py"
    written = p.save(out)
    for name in ["trajectory.txt", "keyframes.txt", "metrics.json", "report.html", "map/map.ply",
                 "map/map.json"]:
        assert (out / name).is_file(), name
    assert abs(written["ate_rmse_m"] - cli["ate_rmse_m"]) < ate_tol
    assert np.abs(read_tum(out / "trajectory.txt")[:, 1:4] - theirs).max() < pos_tol
    assert xgs.Map.load(out / "map").positions.shape == m.positions.shape
    with pytest.raises(ValueError, match="finished"):
        p.process(np.zeros((36, 48, 3), np.uint8), np.ones((36, 48), np.float32))


def test_run_from_python_refuses_a_used_folder(tiny_seq, tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "metrics.json").write_text("{}")
    with pytest.raises(ValueError, match="not empty"):
        xgs.run(str(tiny_seq), tmp_path / "x", config=TINY)
    with pytest.raises(TypeError, match="unknown option"):
        xgs.run(str(tiny_seq), tmp_path / "y", config=TINY, max_frame=2)
    with pytest.raises(FileNotFoundError):
        xgs.run(str(tmp_path / "nowhere"), tmp_path / "z")
    with pytest.raises(ValueError, match="unknown field"):
        xgs.run(str(tiny_seq), tmp_path / "w", config={"tracking": {"iterationz": 3}})
    r = subprocess.run([sys.executable, "-m", "xgs", "run", "--mode", "bogus"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "bogus" in r.stderr


def test_bad_input_is_a_python_exception_naming_the_problem(tiny_seq):
    f0 = frames_of(tiny_seq, max_frames=1)[0]
    rgb, depth = f0["rgb"], f0["depth"]
    p = xgs.Perceiver(xgs.open(str(tiny_seq)).intrinsics, config=TINY)
    bad = [
        (TypeError, "rgb: expected a uint8 or float32", dict(rgb=rgb.astype(np.int32), depth=depth)),
        (ValueError, r"rgb: shape \[36, 48, 4\]", dict(rgb=np.zeros((36, 48, 4), np.uint8), depth=depth)),
        (ValueError, r"outside \[0, 1\]", dict(rgb=rgb.astype(np.float32), depth=depth)),
        (TypeError, "depth: expected a float32", dict(rgb=rgb, depth=depth.astype(np.float64))),
        (ValueError, r"depth: shape \(36, 47\)", dict(rgb=rgb, depth=depth[:, :47])),
        (ValueError, "depth is NaN at pixel", dict(rgb=rgb, depth=np.where(depth > 0, np.nan, depth).astype(np.float32))),
        (ValueError, "frame is 24×18, the sequence's camera 48×36",
         dict(rgb=rgb[::2, ::2].copy(), depth=depth[::2, ::2].copy())),
        (ValueError, "no depth image", dict(rgb=rgb)),
        (ValueError, "not a rotation", dict(rgb=rgb, depth=depth, prior_pose=np.diag([2.0, 1, 1, 1]))),
        (ValueError, "last row", dict(rgb=rgb, depth=depth, gt_pose=np.ones((4, 4)))),
        (ValueError, "region id 7 has no row", dict(rgb=rgb, depth=depth, features=(
            np.full((36, 48), 7, np.uint16), np.ones((2, 4), np.float32)))),
        (ValueError, "region map is 24×18", dict(rgb=rgb, depth=depth, features=(
            np.zeros((18, 24), np.uint16), np.ones((2, 4), np.float32)))),
        (TypeError, "features: expected", dict(rgb=rgb, depth=depth, features=np.ones((4, 4)))),
    ]
    for exc, msg, kw in bad:
        with pytest.raises(exc, match=msg):
            p.process(**kw)
    assert p.frames == 0  # nothing went through
    # The GIL is released while the GPU works: a Python thread keeps counting meanwhile.
    count, stop = [0], threading.Event()

    def counter():  # wakes every millisecond; each wake needs the GIL
        while not stop.wait(0.001):
            count[0] += 1

    t = threading.Thread(target=counter)
    t.start()
    t0 = time.monotonic()
    r = p.process(rgb, depth, timestamp=5.0)
    during = time.monotonic() - t0
    stop.set()
    t.join()
    assert r.index == 0 and r.keyframe
    assert during > 0.2 and count[0] > 100 * during, (count[0], during)
    with pytest.raises(ValueError, match="not after the previous"):
        p.process(rgb, depth, timestamp=5.0)
    with pytest.raises(ValueError, match="not a keyframe"):
        p._p.add_semantics(3, np.ones((4, 2, 2), np.float32))
    for cfg, msg in [({"mode": "rgbx"}, "unknown variant"), ({"tracking": {"iterations": -1}}, "invalid value"),
                     ({"downscale": 2}, "downscale")]:
        with pytest.raises(ValueError, match=msg):
            xgs.Perceiver(p.intrinsics, config=cfg)
    with pytest.raises(ValueError, match="mode"):
        xgs.Perceiver(p.intrinsics, mode="depth")
    with pytest.raises(ValueError, match="bad intrinsics"):
        xgs.Perceiver({**p.intrinsics, "fx": -1.0})
    with pytest.raises(ValueError, match="missing"):
        xgs.Perceiver({"fx": 1.0})


def test_intrinsics_from_the_usual_camera_apis():
    class RealSense:  # pyrealsense2.intrinsics' attribute names
        fx, fy, ppx, ppy, width, height = 60.0, 61.0, 31.5, 23.5, 64, 48

    class CameraInfo:  # sensor_msgs/CameraInfo
        k = [60.0, 0, 31.5, 0, 61.0, 23.5, 0, 0, 1]
        width, height = 64, 48

    want = {"fx": 60.0, "fy": 61.0, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}
    assert xgs.intrinsics(RealSense()) == want
    assert xgs.intrinsics(CameraInfo()) == want
    assert xgs.intrinsics(np.array(CameraInfo.k).reshape(3, 3), 64, 48) == want
    with pytest.raises(ValueError):
        xgs.intrinsics({"fx": 1.0})


def test_prior_callback_drives_rgb_prior_mode(tiny_seq):
    frames = frames_of(tiny_seq)
    by_image = {f["rgb"].tobytes(): f for f in frames}
    rng = np.random.default_rng(0)
    calls = []

    def prior(rgb):  # a "VFM" from the scene's own depth, 2 % noise, no pose
        calls.append(threading.current_thread().name)
        d = by_image[rgb.tobytes()]["depth"]
        noisy = d * (1 + 0.02 * rng.standard_normal(d.shape))
        return np.where(d > 0, noisy, 0).astype(np.float32), None

    p = xgs.Perceiver(xgs.open(str(tiny_seq)).intrinsics, config=TINY, mode="rgb_prior", prior=prior)
    assert p.mode == "rgb_prior"
    for f in frames:
        r = p.process(f["rgb"], timestamp=f["timestamp"], gt_pose=f["gt_pose"])
        assert not r.lost
    m, metrics = p.finish()
    assert len(calls) == FRAMES
    t = metrics["timings_ms"]["prior_callback"]
    assert t["calls"] == FRAMES and t["total_ms"] > 0
    assert metrics["ate_rmse_m"] < 0.1, metrics["ate_rmse_m"]
    # A prior given with the frame wins over the callback.
    quick = {**TINY, "mapping": {"initial_iterations": 2}}
    p2 = xgs.Perceiver(p.intrinsics, config=quick, mode="rgb_prior", prior=prior)
    p2.process(frames[0]["rgb"], prior_depth=frames[0]["depth"])
    assert len(calls) == FRAMES
    bad = xgs.Perceiver(p.intrinsics, config=TINY, mode="rgb_prior", prior=lambda rgb: None)
    with pytest.raises(TypeError, match="prior callback"):
        bad.process(frames[0]["rgb"])


def test_encoder_callback_runs_for_keyframes_only_off_the_tracking_thread(tiny_seq):
    frames = frames_of(tiny_seq)
    assert "features" in frames[0]
    by_image = {f["rgb"].tobytes(): f["features"] for f in frames}
    seen = []

    def encoder(rgb):  # looks up the synthetic regions' features (ids, table)
        seen.append(threading.current_thread().name)
        time.sleep(0.2)  # a slow model: tracking must not wait for it
        return by_image[rgb.tobytes()]

    cfg = {**TINY, "semantic": {"enabled": True, "codewords": 8, "vq_features": 200}}
    p = xgs.Perceiver(xgs.open(str(tiny_seq)).intrinsics, config=cfg, encoder=encoder)
    keyframes = 0
    for f in frames:
        r = p.process(f["rgb"], f["depth"], timestamp=f["timestamp"], gt_pose=f["gt_pose"])
        keyframes += r.keyframe
    m, metrics = p.finish()
    assert keyframes >= 1 and len(seen) == keyframes == metrics["keyframes"]
    assert all(n.startswith("xgs-encoder") for n in seen)
    t = metrics["timings_ms"]["encoder_callback"]
    assert t["calls"] == keyframes and t["total_ms"] >= 200 * keyframes
    # The late features reached mapping: the map is semantic, D from the table.
    assert m.codewords == 8 and m.dim == frames[0]["features"][1].shape[1]
    assert np.isfinite(m.logits).all() and np.abs(m.logits).max() > 0


def test_encoder_errors_surface(tiny_seq):
    f = frames_of(tiny_seq, max_frames=1)[0]

    def encoder(rgb):
        raise RuntimeError("model exploded")

    p = xgs.Perceiver(xgs.open(str(tiny_seq)).intrinsics, config=TINY, encoder=encoder)
    # From the next call that collects the encoder's results (this one, or finish()).
    with pytest.raises(RuntimeError, match="model exploded"):
        p.process(f["rgb"], f["depth"])
        p.finish()


CTRL_C = r"""
import signal, sys, numpy as np, xgs
# A child of a background job inherits SIGINT ignored, and Python then installs no handler:
# ask for the default one, which raises KeyboardInterrupt, whoever started the tests.
signal.signal(signal.SIGINT, signal.default_int_handler)
sys.path.insert(0, sys.argv[2])
from conftest import TINY
seq = xgs.open(sys.argv[1])
frames = list(seq)[:4]
p = xgs.Perceiver(seq.intrinsics, config={**TINY, "tracking": {"iterations": 30, "convergence": 1e-12}})
i = 0
try:
    while True:
        f = frames[i % len(frames)]
        p.process(f["rgb"], f["depth"], timestamp=float(i))
        i += 1
        if i == 2:
            print("ready", flush=True)
except KeyboardInterrupt:
    print("interrupted", flush=True)
m, metrics = p.finish()
print("finished", metrics["frames"], len(m), flush=True)
"""


def test_ctrl_c_raises_keyboard_interrupt_within_a_second_and_finish_works(tiny_seq, tmp_path):
    script = tmp_path / "ctrl_c.py"
    script.write_text(CTRL_C)
    child = subprocess.Popen(
        [sys.executable, str(script), str(tiny_seq), os.path.dirname(__file__)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert child.stdout.readline().strip() == "ready", child.stderr.read()
        time.sleep(0.3)  # inside a frame's tracking (30 iterations, no early stop: seconds)
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        line = child.stdout.readline().strip()
        waited = time.monotonic() - sent
        assert line == "interrupted", child.stderr.read()
        assert waited < 1.0, f"KeyboardInterrupt after {waited:.2f} s"
        out, err = child.communicate(timeout=300)
        assert child.returncode == 0, err
        words = out.split()
        assert words[0] == "finished" and int(words[1]) >= 2 and int(words[2]) > 0
    finally:
        if child.poll() is None:
            child.kill()


@pytest.mark.parametrize("layout", ["tum", "replica", "scannet", "generic", "mcap"])
def test_open_gives_the_arrays_process_takes(tmp_path, layout):
    path = xgs.synth(str(tmp_path / layout), width=16, height=12, frames=2, layout=layout)
    seq = xgs.open(path)
    assert len(seq) == 2 and seq.intrinsics["width"] == 16 and len(frames_of(path)) == 2
    f = next(iter(seq))
    assert f["rgb"].shape == (12, 16, 3) and f["rgb"].dtype == np.uint8
    assert f["depth"].shape == (12, 16) and f["depth"].dtype == np.float32
    assert np.array(f["gt_pose"]).shape == (4, 4)
    ids, table = f["features"]
    assert ids.shape == (12, 16) and table.ndim == 2
    with pytest.raises(FileNotFoundError):
        xgs.open(str(tmp_path / "missing"))


def test_import_is_quiet_without_a_display():
    env = {k: v for k, v in os.environ.items() if k not in ("XDG_RUNTIME_DIR", "NODEVICE_SELECT")}
    r = subprocess.run([sys.executable, "-c", "import xgs; print(xgs.adapter())"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "XDG_RUNTIME_DIR" not in r.stderr, r.stderr


def write_png16(path, a):
    """A 16-bit grayscale PNG (no imaging library needed)."""
    import struct
    import zlib

    def chunk(t, data):
        c = struct.pack(">I", len(data)) + t + data
        return c + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)

    h, w = a.shape
    raw = b"".join(b"\0" + a[y].astype(">u2").tobytes() for y in range(h))
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    path.write_bytes(png)


def test_a_wrong_size_depth_after_the_first_frame_stops_a_downscaled_run(tiny_seq, tmp_path):
    # The report: TUM with its second frame's depth at half size and --downscale.
    import shutil

    seq = tmp_path / "seq"
    shutil.copytree(tiny_seq, seq)
    second = sorted((seq / "depth").iterdir())[1]
    write_png16(second, np.full((18, 24), 5000, np.uint16))
    with pytest.raises(ValueError, match=f"{second.name}.*(size mismatch|depth is 24×18)"):
        xgs.run(str(seq), tmp_path / "out", config=TINY, downscale=2, max_frames=3)
