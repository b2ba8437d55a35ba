"""xgs.batch: many sequences on a local Ray instance, one broken on purpose; resumable; the
adapter mapping of Ray's GPU ids."""

import json
import shutil

import pytest

import xgs
from conftest import TINY
from xgs.batch import COLUMNS, adapter_for, run_many


def test_adapter_for_maps_scheduler_gpu_ids_to_adapter_indices():
    assert adapter_for([2]) == "#2"
    assert adapter_for(["1", "3"]) == "#1"
    assert adapter_for([], "4,5") == "#4"
    assert adapter_for([], "") is None
    assert adapter_for([]) is None
    assert adapter_for([], "-1") is None
    with pytest.raises(ValueError, match="not an index"):
        adapter_for(["GPU-5b3c1a2e-0000"])


def test_run_many_on_ray(tmp_path):
    import ray

    seqs = []
    for i in range(2):
        seqs.append(tmp_path / "data" / f"room{i}")
        xgs.synth(str(seqs[-1]), width=32, height=24, frames=12, seed=i)
    broken = tmp_path / "data" / "broken"
    shutil.copytree(seqs[0], broken)
    (broken / "rgb" / sorted(p.name for p in (broken / "rgb").iterdir())[1]).unlink()
    seqs.insert(1, broken)
    out = tmp_path / "runs"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        rows = run_many(seqs, out, config=TINY, max_frames=3)
        assert [r["name"] for r in rows] == ["room0", "broken", "room1"]
        assert [r["status"] for r in rows] == ["done", "failed", "done"]
        assert "rgb/" in rows[1]["error"] and "not found" in rows[1]["error"], rows[1]["error"]
        for r in (rows[0], rows[2]):
            assert r["frames"] == 3 and r["ate_rmse_m"] is not None and r["seconds"] > 0
            assert (out / r["name"] / "metrics.json").is_file()
        lines = (out / "runs.csv").read_text().splitlines()
        assert lines[0].split(",") == list(COLUMNS) and len(lines) == 4
        assert json.loads((out / "runs.json").read_text()) == rows
        # Resumable: a second call skips the finished sequences, retries the failed one.
        again = run_many(seqs, out, config=TINY, max_frames=3)
        assert [r["status"] for r in again] == ["skipped", "failed", "skipped"]
        assert again[0]["ate_rmse_m"] == rows[0]["ate_rmse_m"]
    finally:
        ray.shutdown()
