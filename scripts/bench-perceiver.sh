#!/usr/bin/env bash
# Perceiver benchmark on TUM fr1/xyz (or any sequence): RGB-D, RGB + simulated prior, RGB-only,
# and variants, each run's metrics.json kept under OUT. Usage:
#   scripts/bench-perceiver.sh XGS_BINARY SEQ OUT [extra xgs run flags]
# The table it prints is what docs/benchmarks.md's Perceiver table quotes (adapter from metrics.json).
set -euo pipefail
xgs=$1 seq=$2 out=$3
shift 3
mkdir -p "$out"
run() {
    local name=$1
    shift
    local t0=$(date +%s.%N)
    "$xgs" run "$seq" --out "$out/$name" --force --quiet "$@" >"$out/$name.log" 2>&1 || {
        echo "$name: FAILED"; tail -5 "$out/$name.log"; return 0; }
    local t1=$(date +%s.%N)
    python3 - "$out/$name/metrics.json" "$name" "$t0" "$t1" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
ate = m.get("ate_rmse_m")
t = m["timings_ms"]
def per(k):
    v = t.get(k)
    return "%.2f" % (v["total_ms"] / v["calls"]) if v else "-"
print("%-22s ATE %s cm  PSNR %s  SSIM %s  FPS %.2f  kf %d  G %d  lost %d  wall %.1fs  trk fwd/bwd %s/%s ms  map fwd/bwd %s/%s ms" % (
    sys.argv[2], "%.3f" % (ate * 100) if ate is not None else "n/a",
    "%.2f" % m["psnr"] if m.get("psnr") else "n/a", "%.3f" % m["ssim"] if m.get("ssim") else "n/a",
    m["fps"], m["keyframes"], m["gaussians"], len(m["lost_frames"]), float(sys.argv[4]) - float(sys.argv[3]),
    per("tracking_fwd"), per("tracking_bwd"), per("mapping_fwd"), per("mapping_bwd")))
PY
}
run rgbd "$@"
run rgbd-sequential --sequential "$@"
run rgbd-insert2 --config <(printf '[mapping]\ninsert_downsample = 2\n') "$@"
run rgbd-track-stride2 --config <(printf '[tracking]\nstride = 2\n') "$@"
run rgb-prior-simulated --mode rgb_prior --simulate-prior "$@"
run rgb-only --mode rgb "$@"
head -1 "$out/rgbd/metrics.json" >/dev/null && grep -h '"device"' "$out/rgbd/metrics.json"
