#!/usr/bin/env bash
# Whole sequences, every tracker: TUM fr1/xyz (its first 37 frames, then longer spans) and two
# long synthetic sequences (`xgs synth`, arc and sweep), each run with the default tracker,
# `--sequential` and the Adam tracker. One line per run: frames, ATE, the first frame whose
# position error (first pose from ground truth, no alignment) passes 5 cm, lost frames, FPS,
# non-keyframe PSNR and tracking ms. Every run's metrics.json and trajectory stay under OUT.
#   scripts/bench-long.sh XGS FR1_FOLDER OUT
# Knobs (environment): REAL="37 200" (fr1 spans; "all" = every frame), SYNTH=300 (frames of
# each synthetic sequence, 0: none), SIZE="640 480" (synthetic), DOWNSCALE=1 (real),
# TRACKERS="default sequential adam", PROFILE=gpu (or cpu, for lavapipe), CONFIG (a TOML file
# every run reads, e.g. to compare a tracker setting).
set -u
X=$1 S=$2 T=$3
REAL=${REAL-37 200} SYNTH=${SYNTH:-300} SIZE=${SIZE:-640 480} DOWNSCALE=${DOWNSCALE:-1}
TRACKERS=${TRACKERS:-default sequential adam} PROFILE=${PROFILE:-gpu}
mkdir -p "$T"
first_over() { python3 - "$@" <<'PY'
import bisect, json, sys
gt_path, est_path, metrics = sys.argv[1:4]
def load(p):
    rows = []
    for line in open(p):
        if line.strip() and not line.startswith("#"):
            v = line.split()
            rows.append((float(v[0]), [float(x) for x in v[1:4]]))
    return rows
try:
    gt, est, m = load(gt_path), load(est_path), json.load(open(metrics))
except Exception as e:
    print("FAILED (%s)" % e); sys.exit(0)
ts = [t for t, _ in gt]
first, worst = None, 0.0
for i, (t, p) in enumerate(est):
    j = bisect.bisect_left(ts, t)
    j = min((k for k in (j - 1, j) if 0 <= k < len(ts)), key=lambda k: abs(ts[k] - t))
    e = sum((a - b) ** 2 for a, b in zip(p, gt[j][1])) ** 0.5
    worst = max(worst, e)
    if first is None and e > 0.05:
        first = i
f = lambda v, s=1.0, n=2: ("%." + str(n) + "f") % (v * s) if isinstance(v, (int, float)) else "n/a"
tm = m.get("tracking_ms") or {}
print("frames %4d  ATE %6s cm  first >5cm %5s  worst %6s cm  lost %3d  FPS %5s  nkfPSNR %5s  track p50 %s ms%s" % (
    m["frames"], f(m.get("ate_rmse_m"), 100, 3), "-" if first is None else first, f(worst, 100),
    len(m.get("lost_frames", [])), f(m.get("fps")), f(m.get("nonkeyframe_psnr")),
    f(tm.get("p50")), "  PARTIAL" if m.get("partial") else ""))
PY
}
run() { # name sequence-folder args...
    local name=$1 seq=$2; shift 2
    for tr in $TRACKERS; do
        local extra=()
        case $tr in
            sequential) extra=(--sequential) ;;
            adam) extra=(--config "$T/adam.toml") ;;
        esac
        [ -n "${CONFIG:-}" ] && [ "$tr" != adam ] && extra+=(--config "$CONFIG")
        local out="$T/$name-$tr" t0=$SECONDS
        "$X" run "$seq" "$@" "${extra[@]}" --profile "$PROFILE" --out "$out" --force --quiet \
            >"$out.log" 2>&1 || tail -2 "$out.log"
        printf "%-24s %-10s %4ds  %s\n" "$name" "$tr" $((SECONDS - t0)) \
            "$(first_over "$seq/groundtruth.txt" "$out/trajectory.txt" "$out/metrics.json")"
    done
}
{ cat "${CONFIG:-/dev/null}"; printf '[tracking]\nmethod = "adam"\n'; } >"$T/adam.toml"
"$X" info 2>&1 | head -2
date -u +"%Y-%m-%d %H:%M UTC"
scale=(); [ "$DOWNSCALE" -gt 1 ] && scale=(--downscale "$DOWNSCALE")
for n in $REAL; do
    if [ "$n" = all ]; then run "fr1xyz-all" "$S" "${scale[@]}"
    else run "fr1xyz-$n" "$S" --max-frames "$n" "${scale[@]}"; fi
done
if [ "$SYNTH" -gt 0 ]; then
    read -r w h <<<"$SIZE"
    for motion in arc sweep; do
        seq="$T/synth-$motion"
        [ -f "$seq/groundtruth.txt" ] || "$X" synth --out "$seq" --frames "$SYNTH" --width "$w" --height "$h" \
            --motion "$motion" >"$seq.log" 2>&1 || tail -2 "$seq.log"
        run "synth-$motion-$SYNTH" "$seq"
    done
fi
echo done
