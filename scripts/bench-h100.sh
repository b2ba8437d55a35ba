#!/usr/bin/env bash
# One H100 call: the real-time, rasterizer and semantic measurements, summary lines only. Run from the repo
# root on the GPU machine with the release binaries at .bin/xgs (this tree) and .bin/xgs-base (a
# baseline build), TUM fr1/xyz at .data/tum_fr1_xyz, MiniLM class embeddings (xgs.thinker.MiniLMText
# of the scene classes + "object", "things", "stuff", "texture") at .bin/minilm_table.json, and
# OUT set to a folder for the logs. Raw output of 2026-12-15: docs/bench/h100-2026-12-15-session.txt.
set -u
for f in .gl/*.deb; do dpkg -x "$f" / >/dev/null 2>&1; done; ldconfig
export VK_DRIVER_FILES=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
R=$PWD; X=$R/.bin/xgs; B=$R/.bin/xgs-base; S=$R/.data/tum_fr1_xyz; T=/tmp/b; mkdir -p $T
nvidia-smi --query-gpu=name,driver_version --format=csv,noheader
$X info 2>&1 | head -4
summ() { python3 - "$@" <<'PY'
import json, sys
name, d = sys.argv[1], sys.argv[2]
try:
    m = json.load(open(d + "/metrics.json"))
except Exception as e:
    print(name, "FAILED", e); sys.exit(0)
f = lambda v, s=1.0, n=3: ("%." + str(n) + "f") % (v * s) if isinstance(v, (int, float)) else "n/a"
t = m.get("timings_ms", {})
sem = t.get("semantic_phase")
print("%-16s FPS %6.2f ATE %s cm sim3 %s cm kfPSNR %s nkfPSNR %s SSIM %s kf %d G %d it %s mIoU %s sem %s ms/kf phases %s" % (
    name, m["fps"], f(m.get("ate_rmse_m"), 100), f(m.get("ate_sim3_m"), 100), f(m.get("psnr"), 1, 2),
    f(m.get("nonkeyframe_psnr"), 1, 2), f(m.get("ssim")), m["keyframes"], m["gaussians"],
    m.get("tracking_iterations", "-"), f(m.get("semantic_miou")),
    f(sem["total_ms"] / max(sem["calls"], 1), 1, 1) if sem else "-",
    " ".join("%s=%.1f" % (k, v) for k, v in m.get("phases_s", []))))
PY
}
echo "== previous defaults (main before this session) vs this build, fr1/xyz 640x480"
$B run $S --out $T/base-rgbd --quiet >/dev/null 2>&1; summ base-rgbd $T/base-rgbd
$B run $S --out $T/base-rgb --quiet --mode rgb >/dev/null 2>&1; summ base-rgb $T/base-rgb
echo "== scripts/bench-realtime.sh"
timeout 170 scripts/bench-realtime.sh $X $S $T/rt 2>&1 | tee $OUT/realtime.txt
for r in rgbd rgb-only; do python3 -c "import json;m=json.load(open('$T/rt/$r/metrics.json'));print('$r ate_sim3_m',m.get('ate_sim3_m'),'psnr_exact',m.get('psnr_exact'))" 2>/dev/null; done
echo "== xgs bench semantic (fr1 map, first keyframe's view)"
timeout 90 $X bench semantic --ply $T/rt/rgbd/map/map.ply --keyframes $T/rt/rgbd/keyframes.txt --codewords 64 --dim 512 --width 640 --height 480 --strides 1,2,4,8 2>&1 | tee $OUT/semantic.txt
echo "== xgs bench semantic (random 250k)"
timeout 60 $X bench semantic --gaussians 250000 --strides 1,2,4,8 2>&1 | tee -a $OUT/semantic.txt
echo "== pipeline with dense D=512 80x60 random features vs without"
python3 -c "
import numpy as np, glob, os
d='$T/dense/dense'; os.makedirs(d, exist_ok=True)
rng=np.random.default_rng(0)
for p in glob.glob('$S/rgb/*.png'):
    np.save(d+'/'+os.path.splitext(os.path.basename(p))[0]+'.npy', rng.random((512,60,80), dtype=np.float32))
" && { $X run $S --semantic-dir $T/dense --out $T/with --quiet >$T/with.log 2>&1 || tail -3 $T/with.log; summ with-sem $T/with; }
$X run $S --no-semantics --out $T/without --quiet >/dev/null 2>&1; summ without-sem $T/without
echo "== xgs bench thinker"
timeout 60 $X bench thinker 2>&1 | tee $OUT/thinker.txt
echo "== built-in synthetic scene (README's first command)"
( cd $T && time $X run --out $T/demo --quiet >/dev/null 2>&1 ); summ demo $T/demo
echo "== synthetic 320x240, 40 frames: semantic mIoU (random 16-d, MiniLM 384-d) and grounding"
$X synth --out $T/syn16 --frames 40 --width 320 --height 240 >/dev/null && $X run $T/syn16 --out $T/run16 --quiet >/dev/null 2>&1; summ syn16 $T/run16
$X synth --out $T/syn --frames 40 --width 320 --height 240 --embeddings $R/.bin/minilm_table.json >/dev/null && $X run $T/syn --out $T/synrun --quiet >/dev/null 2>&1; summ syn-minilm $T/synrun
$X eval grounding $T/synrun/map $T/syn --embeddings $R/.bin/minilm_table.json --keyframes $T/synrun/keyframes.txt 2>&1 | tee $OUT/grounding.txt
cp $T/rt/rgbd/metrics.json $OUT/metrics-rgbd.json 2>/dev/null; cp $T/with/metrics.json $OUT/metrics-with-sem.json 2>/dev/null
echo done
