#!/usr/bin/env bash
# Sequences per hour on one GPU and on all GPUs of the host, through xgs.batch.run_many
# on a local Ray instance (one GPU per task). Needs the wheel installed with its ray extra and an
# `xgs` binary for `xgs synth`. Usage, on the GPU machine:
#   scripts/bench-batch.sh XGS_BINARY FR1_FOLDER OUT
# Makes 7 synthetic 640×480 sequences (seeds 1..7) plus FR1_FOLDER, runs them with
# num_gpus = 1 and with every GPU nvidia-smi lists, and prints sequences/hour, per-sequence FPS,
# mean GPU utilisation (nvidia-smi, sampled every second) and the largest ATE difference
# between the two runs (sequential mode: results must match, < 1e-4 m).
set -euo pipefail
X=$1 S=$2 T=$3
mkdir -p "$T/seqs"
for i in 1 2 3 4 5 6 7; do
    [ -d "$T/seqs/syn$i" ] || "$X" synth --out "$T/seqs/syn$i" --frames 60 --width 640 --height 480 --seed "$i" >/dev/null
done
[ -e "$T/seqs/fr1" ] || ln -s "$(realpath "$S")" "$T/seqs/fr1"
gpus=$(nvidia-smi -L | wc -l)
for n in 1 "$gpus"; do
    rm -rf "$T/out-$n"
    nvidia-smi --query-gpu=utilization.gpu --format=csv,noheader,nounits -l 1 >"$T/util-$n.txt" &
    smi=$!
    python3 - "$T" "$n" <<'PY'
import json, sys, time
from pathlib import Path
import ray
from xgs.batch import run_many
root, n = Path(sys.argv[1]), int(sys.argv[2])
ray.init(num_gpus=n, include_dashboard=False)
seqs = sorted((root / "seqs").iterdir())
t0 = time.time()
rows = run_many(seqs, root / f"out-{n}", config={"parallel": False})
dt = time.time() - t0
ok = [r for r in rows if r["status"] == "done"]
print(f"{n} GPU(s): {len(ok)}/{len(rows)} sequences in {dt:.1f} s = {3600 * len(ok) / dt:.1f} sequences/hour")
for r in rows:
    print(f"  {r['name']:<8} {r['status']:<7} FPS {r['fps']} ATE {r['ate_rmse_m']} {r['error'] or ''}")
PY
    kill $smi
    python3 -c "v=[float(x) for x in open('$T/util-$n.txt') if x.strip()]; print('  GPU utilisation mean %.0f%% over %d samples' % (sum(v)/max(len(v),1), len(v)))"
done
python3 - "$T" "$gpus" <<'PY'
import json, sys
from pathlib import Path
root, n = Path(sys.argv[1]), sys.argv[2]
a = {r["name"]: r for r in json.load(open(root / "out-1" / "runs.json"))}
b = {r["name"]: r for r in json.load(open(root / f"out-{n}" / "runs.json"))}
d = max(abs((a[k]["ate_rmse_m"] or 0) - (b[k]["ate_rmse_m"] or 0)) for k in a if k in b)
print(f"largest ATE difference 1 GPU vs {n}: {d:.2e} m")
PY
