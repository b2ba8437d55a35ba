#!/usr/bin/env bash
# Tracking at camera rate in one GPU call: this build vs a baseline build on TUM fr1/xyz
# (640×480), parallel with bounded lag vs sequential vs the Adam tracker, the frame-rate budget
# (`schedule.target_fps`) and the README's first command. Usage (repo root, on the GPU machine):
#   scripts/bench-tracking.sh NEW_XGS BASE_XGS FR1_FOLDER OUT
# Prints one summary line per run (FPS, tracking p50/p95 ms, wait-for-map p50/p95 ms, lag p95
# in iterations, ATE, PSNR, phases); every run's metrics.json stays under OUT.
set -u
X=$1 B=$2 S=$3 T=$4
mkdir -p "$T"
summ() { python3 - "$@" <<'PY'
import json, sys
name, d = sys.argv[1], sys.argv[2]
try:
    m = json.load(open(d + "/metrics.json"))
except Exception as e:
    print("%-22s FAILED %s" % (name, e)); sys.exit(0)
f = lambda v, s=1.0, n=3: ("%." + str(n) + "f") % (v * s) if isinstance(v, (int, float)) else "n/a"
t = m.get("timings_ms", {})
tr = t.get("tracking")
tm = m.get("tracking_ms") or {}
wm = m.get("wait_for_map_ms") or {}
lg = m.get("lag_iterations") or {}
print("%-22s FPS %6.2f track p50 %s p95 %s mean %s ms  wait p50 %s p95 %s ms  lag p95 %s  ATE %s cm sim3 %s  kfPSNR %s nkfPSNR %s SSIM %s  kf %d G %d it %s lost %d  phases %s" % (
    name, m["fps"], f(tm.get("p50"), 1, 2), f(tm.get("p95"), 1, 2),
    f(tr["total_ms"] / max(tr["calls"], 1), 1, 2) if tr else "-",
    f(wm.get("p50"), 1, 1), f(wm.get("p95"), 1, 1), f(lg.get("p95"), 1, 0),
    f(m.get("ate_rmse_m"), 100), f(m.get("ate_sim3_m"), 100), f(m.get("psnr"), 1, 2),
    f(m.get("nonkeyframe_psnr"), 1, 2), f(m.get("ssim")), m["keyframes"], m["gaussians"],
    m.get("tracking_iterations", "-"), len(m.get("lost_frames", [])),
    " ".join("%s=%.2f" % (k, v) for k, v in m.get("phases_s", []))))
PY
}
run() { # name binary out-subdir args...
    local name=$1 bin=$2; shift 2
    # BENCH_RUNS="new-rgbd base-rgbd ...": only those runs (a short device lease).
    if [ -n "${BENCH_RUNS:-}" ] && ! [[ " $BENCH_RUNS " == *" $name "* ]]; then return 0; fi
    "$bin" run "$@" --out "$T/$name" --force --quiet >"$T/$name.log" 2>&1 || tail -3 "$T/$name.log"
    summ "$name" "$T/$name"
}
cfg() { printf "$1" >"$T/$2.toml"; echo "$T/$2.toml"; }
"$X" info 2>&1 | head -2
echo "== fr1/xyz 640x480 (37 frames)"
run base-rgbd "$B" "$S"
run new-rgbd "$X" "$S"
run new-rgbd-sequential "$X" "$S" --sequential
run new-rgbd-adam "$X" "$S" --config "$(cfg '[tracking]\nmethod = "adam"\n' adam)"
run new-rgbd-lag10 "$X" "$S" --config "$(cfg '[schedule]\nmax_lag = 10\n' lag10)"
run new-rgbd-fps30 "$X" "$S" --config "$(cfg '[schedule]\ntarget_fps = 30.0\n' fps30)"
run new-rgbd-fps30-seq "$X" "$S" --sequential --config "$T/fps30.toml"
run new-rgbd-refine5 "$X" "$S" --config "$(cfg '[tracking]\nrefine_iterations = 5\n' refine5)"
run new-rgbd-stride3 "$X" "$S" --stride 3
[ -n "${BENCH_RUNS:-}" ] && { echo done; exit 0; }
echo "== built-in synthetic scene (README's first command)"
( cd "$T" && TIMEFORMAT="base demo wall %R s" && time "$B" run --out "$T/base-demo" --quiet >/dev/null 2>&1 )
summ base-demo "$T/base-demo"
( cd "$T" && TIMEFORMAT="new demo wall %R s" && time "$X" run --out "$T/new-demo" --quiet >/dev/null 2>&1 )
summ new-demo "$T/new-demo"
echo done
