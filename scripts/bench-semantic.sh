#!/usr/bin/env bash
# The semantic half's figures for two builds in one run: `xgs bench semantic` of NEW and BASE (release
# binaries, e.g. this branch and main) alternately, RUNS times each, on the same map and view,
# then one table: every figure's runs for BASE and NEW and the ratio of their medians.
#
#   scripts/bench-semantic.sh NEW BASE [MAP_DIR]
#
# MAP_DIR is an `xgs run` output (map/map.ply and keyframes.txt; without it: random Gaussians).
# Environment: SIZE (default 160x120; the H100 figures are at 640x480), STRIDES (1,2,4), REPS (3),
# WARMUP (1), RUNS (2), THINKER=1 to add `xgs bench thinker` (relevance over 1M Gaussians and
# the heatmap at SIZE over 300k: the H100 figures), OUT (a folder for the raw logs, default
# /tmp/bench-semantic). The BASE binary may predate some figures (VQ GPU time, the feature
# render of the same map): those show as "-" for it, and the feature render ratio uses each
# binary's own semantic render against NEW's feature render of the same run pair (the feature
# render's kernels are not part of the semantic work).
#
# Lavapipe, 2026-12-21: docs/bench/lavapipe-2026-12-21-semantic.txt. H100 (one call):
#   SIZE=640x480 STRIDES=1,2,4,8 REPS=20 WARMUP=3 THINKER=1 \
#     scripts/bench-semantic.sh .bin/xgs .bin/xgs-base /tmp/b/rt/rgbd
set -euo pipefail
NEW=${1:?usage: bench-semantic.sh NEW BASE [MAP_DIR]}
BASE=${2:?usage: bench-semantic.sh NEW BASE [MAP_DIR]}
MAP=${3:-}
SIZE=${SIZE:-160x120}
W=${SIZE%x*}
H=${SIZE#*x}
STRIDES=${STRIDES:-1,2,4}
REPS=${REPS:-3}
WARMUP=${WARMUP:-1}
RUNS=${RUNS:-2}
OUT=${OUT:-/tmp/bench-semantic}
mkdir -p "$OUT"
args=(bench semantic --width "$W" --height "$H" --strides "$STRIDES" --reps "$REPS" --warmup "$WARMUP")
if [ -n "$MAP" ]; then
    args+=(--ply "$MAP/map/map.ply" --keyframes "$MAP/keyframes.txt")
fi
"$NEW" info 2>&1 | head -3
for r in $(seq 1 "$RUNS"); do
    for who in base new; do
        bin=$BASE
        [ "$who" = new ] && bin=$NEW
        "$bin" "${args[@]}" >"$OUT/semantic-$who-$r.txt" 2>&1 || { tail -5 "$OUT/semantic-$who-$r.txt"; exit 1; }
        if [ "${THINKER:-0}" = 1 ]; then
            "$bin" bench thinker --sizes 1000000 --scene 300000 --width "$W" --height "$H" \
                --reps "$REPS" --warmup "$WARMUP" >"$OUT/thinker-$who-$r.txt" 2>&1 || true
        fi
    done
done
head -2 "$OUT/semantic-new-1.txt"
python3 - "$OUT" "$RUNS" <<'PY'
import re, sys, statistics
out, runs = sys.argv[1], int(sys.argv[2])

def grab(text, pattern):
    m = re.search(pattern, text, re.M)
    return float(m.group(1)) if m else None

def figures(who, r):
    t = open(f"{out}/semantic-{who}-{r}.txt").read()
    f = {
        "VQ update, wall ms": grab(t, r"^VQ update .*?: ([\d.]+) ms wall"),
        "VQ update, GPU ms": grab(t, r"^VQ update .*? ([\d.]+) ms GPU"),
        "semantic render, GPU ms": grab(t, r"^semantic render \d+×\d+ .*?: ([\d.]+) ms GPU"),
        "feature render (same map), ms": grab(t, r"^feature render .*?: ([\d.]+) ms"),
    }
    for m in re.finditer(r"^\s*(\d+)\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+×([\d.]+)", t, re.M):
        s = m.group(1)
        f[f"grid s={s}: fwd+bwd ms"] = float(m.group(6))
        if s != "1":
            f[f"grid s={s}: speed-up vs s=1"] = float(m.group(8))
    try:
        th = open(f"{out}/thinker-{who}-{r}.txt").read()
        f["relevance 1M, ms"] = grab(th, r"^\s*1000000\s+[\d.]+\s+([\d.]+)")
        f["heatmap, FPS"] = grab(th, r"^heatmap .*?= ([\d.]+) FPS")
    except FileNotFoundError:
        pass
    return f

rows = {who: [figures(who, r) for r in range(1, runs + 1)] for who in ("base", "new")}
# Each binary's semantic render against NEW's feature render of the same run pair.
for who in ("base", "new"):
    for r in range(runs):
        sem, feat = rows[who][r]["semantic render, GPU ms"], rows["new"][r]["feature render (same map), ms"]
        rows[who][r]["semantic / feature render"] = sem / feat if sem and feat else None
keys = list(dict.fromkeys(k for who in rows for f in rows[who] for k in f))

def fmt(vals):
    vals = [v for v in vals if v is not None]
    return "–".join(f"{v:.2f}" if v < 100 else f"{v:.0f}" for v in sorted(vals)) if vals else "-"

def med(vals):
    vals = [v for v in vals if v is not None]
    return statistics.median(vals) if vals else None

print(f"{'figure':<34} {'base (runs)':>22} {'new (runs)':>22} {'new/base':>9}")
for k in keys:
    b = [f.get(k) for f in rows["base"]]
    n = [f.get(k) for f in rows["new"]]
    mb, mn = med(b), med(n)
    ratio = f"×{mn / mb:.3f}" if mb and mn else "-"
    print(f"{k:<34} {fmt(b):>22} {fmt(n):>22} {ratio:>9}")
PY
