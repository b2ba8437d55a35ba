#!/usr/bin/env bash
# Camera rate in one call: the schedule's table for this build (and a baseline build, if given)
# on a TUM sequence and the synthetic room, GPU or lavapipe.
#   scripts/bench-schedule.sh XGS SEQ OUT [BASE_XGS]
# Runs: the defaults, --sequential, settled maps only, never waiting (+ target_fps), the first
# 37 frames, and `xgs synth --frames 300` at SYNTH_SIZE (default 640x480) with and without
# semantics. One line per run: FPS, ATE, waiting for the map against the tracking phase,
# mapping iterations per keyframe, the tracker's steps per frame (Gauss–Newton, Adam
# refinement, its closing render), writing outputs. BENCH_RUNS="defaults sequential ..." runs
# only those (a short device lease). Every run's metrics.json stays under OUT.
set -u
X=$1 S=$2 T=$3 B=${4:-}
mkdir -p "$T"
cfg() { printf "$1" >"$T/$2.toml"; echo "$T/$2.toml"; }
summ() { python3 - "$@" <<'PY'
import json, sys
name, d = sys.argv[1], sys.argv[2]
try:
    m = json.load(open(d + "/metrics.json"))
except Exception as e:
    print("%-16s FAILED %s" % (name, e)); sys.exit(0)
t = m.get("timings_ms", {})
ph = dict(m.get("phases_s", []))
per = lambda k: t[k]["total_ms"] / max(t[k]["calls"], 1) if k in t else float("nan")
wait = t.get("wait_for_map", {}).get("total_ms", 0.0) / 1e3
track = ph.get("tracking", float("nan"))
iters = t.get("mapping_fwd", {}).get("calls", 0) / max(m["keyframes"], 1)
miou = m.get("semantic_miou")
print("%-16s FPS %6.2f  ATE %.3f cm  wait %.1f s of %.1f s (%.0f %%)  mapping it/kf %.0f  "
      "track %.1f ms (GN %.1f, refine %.1f, closing render %.1f)  outputs %.2f s%s  lost %d" % (
    name, m["fps"], 100 * (m.get("ate_rmse_m") or float("nan")), wait, track,
    100 * wait / track if track == track and track > 0 else float("nan"), iters,
    per("tracking"), per("tracking_gauss_newton"), per("tracking_refine_steps"),
    per("tracking_refine_outcome"), ph.get("writing outputs", float("nan")),
    "  mIoU %.3f" % miou if miou is not None else "", len(m.get("lost_frames", []))))
PY
}
run() { # name binary args...
    local name=$1 bin=$2; shift 2
    if [ -n "${BENCH_RUNS:-}" ] && ! [[ " $BENCH_RUNS " == *" $name "* ]]; then return 0; fi
    "$bin" run "$@" --out "$T/$name" --force --quiet >"$T/$name.log" 2>&1 || tail -3 "$T/$name.log"
    summ "$name" "$T/$name"
}
"$X" info 2>&1 | head -1
settled=$(cfg '[schedule]\nmax_lag = 0\ninitial_lag = 0\ntrack_during_insertion = false\ntarget_fps = 0.0\n' settled)
free=$(cfg '[schedule]\nmax_lag = 100000\ninitial_lag = 100000\ntrack_during_insertion = true\n' free)
echo "== $S"
[ -n "$B" ] && run base "$B" "$S"
run defaults "$X" "$S"
run sequential "$X" "$S" --sequential
run settled "$X" "$S" --config "$settled" --profile gpu
run never-wait "$X" "$S" --config "$free" --profile gpu
run first-37 "$X" "$S" --max-frames 37
size=${SYNTH_SIZE:-640x480}
if [ -z "${BENCH_RUNS:-}" ] || [[ " $BENCH_RUNS " == *" synth"* ]]; then
    [ -d "$T/synth-input" ] || "$X" synth --out "$T/synth-input" --frames 300 \
        --width "${size%x*}" --height "${size#*x}" >/dev/null
fi
echo "== xgs synth --frames 300, $size"
run synth "$X" "$T/synth-input"
run synth-geometry "$X" "$T/synth-input" --no-semantics
echo done
