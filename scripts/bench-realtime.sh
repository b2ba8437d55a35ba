#!/usr/bin/env bash
# Real-time Perceiver benchmark, one call, summary lines only:
#   scripts/bench-realtime.sh XGS_BINARY SEQ OUT [extra xgs run flags]
# 1. `xgs bench raster` at 300k Gaussians: wall ms of one tracking iteration (stride 1 and the
#    grid strides), a ≤ 0.5 ms target.
# 2. Runs over SEQ (e.g. TUM fr1/xyz 640×480): RGB-D at the defaults and with tracking
#    variants (learning rate ×2, looser convergence, stride-2 grid; same binary, same call),
#    RGB + simulated prior, RGB only.
#    Each prints FPS, ATE (SE(3); Sim(3) for RGB only), keyframe PSNR/SSIM, non-keyframe
#    PSNR/SSIM (MonoGS protocol), tracking iterations per frame and tracking ms per frame.
set -euo pipefail
xgs=$1 seq=$2 out=$3
shift 3
mkdir -p "$out"
# BENCH_SIZES / BENCH_REPS shrink the raster part for a lavapipe smoke test.
sizes=${BENCH_SIZES:-300000}
echo "== xgs bench raster, $sizes Gaussians"
"$xgs" bench raster --sizes "$sizes" --channels 0 --strides 2,4 --reps "${BENCH_REPS:-20}" 2>&1 |
    grep -vE "^\s*$" | tail -n 12 || echo "bench raster: FAILED"

# Tracking variants for the iteration-count A/B,
# against the defaults in the same call. Defaults: lr 1e-3 / 3e-3 (MonoGS), convergence 1e-4.
# BENCH_BASE: TOML (no [tracking] table) under every run's config, e.g. fewer mapping
# iterations for the lavapipe smoke test; empty = the defaults.
printf '%s\n' "${BENCH_BASE:-}" >"$out/defaults.toml"
variant() {
    printf '%s\n[tracking]\n%s\n' "${BENCH_BASE:-}" "$2" >"$out/$1.toml"
}
variant lr2x 'lr_translation = 0.002
lr_rotation = 0.006'
variant conv3e-4 'convergence = 3e-4'
variant lr2x-conv3e-4 'lr_translation = 0.002
lr_rotation = 0.006
convergence = 3e-4'
variant stride2 'stride = 2'

run() {
    local name=$1
    shift
    local t0 t1
    t0=$(date +%s.%N)
    "$xgs" run "$seq" --out "$out/$name" --quiet "$@" >"$out/$name.log" 2>&1 || {
        echo "$name: FAILED"; tail -5 "$out/$name.log"; return 0; }
    t1=$(date +%s.%N)
    python3 - "$out/$name/metrics.json" "$name" "$t0" "$t1" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
t = m["timings_ms"]
def f(v, scale=1.0, d=2):
    return ("%." + str(d) + "f") % (v * scale) if v is not None else "n/a"
trk = t.get("tracking")
frames = max(m["frames"] - 1, 1)
print("%-20s FPS %6.2f  ATE %s cm  Sim3 %s cm  kf PSNR %s SSIM %s  non-kf PSNR %s SSIM %s (%d)  it/frame %.1f  track %s ms/frame  kf %d  G %d  lost %d  wall %.1fs" % (
    sys.argv[2], m["fps"], f(m.get("ate_rmse_m"), 100, 3), f(m.get("ate_sim3_m"), 100, 3),
    f(m.get("psnr")), f(m.get("ssim"), 1, 3), f(m.get("nonkeyframe_psnr")),
    f(m.get("nonkeyframe_ssim"), 1, 3), m.get("nonkeyframes_evaluated", 0),
    m.get("tracking_iterations", 0) / frames,
    f(trk["total_ms"] / trk["calls"] if trk else None), m["keyframes"], m["gaussians"],
    len(m["lost_frames"]), float(sys.argv[4]) - float(sys.argv[3])))
PY
}
echo "== xgs run $seq"
run rgbd --config "$out/defaults.toml" "$@"
for v in lr2x conv3e-4 lr2x-conv3e-4 stride2; do
    run "rgbd-$v" --config "$out/$v.toml" "$@"
done
run rgb-prior-simulated --config "$out/defaults.toml" --mode rgb_prior --simulate-prior "$@"
run rgb-only --config "$out/defaults.toml" --mode rgb "$@"
grep -h '"device"' "$out/rgbd/metrics.json" 2>/dev/null || true
