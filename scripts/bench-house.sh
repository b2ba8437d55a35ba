#!/usr/bin/env bash
# A/B of two builds on one GPU, interleaved in one call: `xgs bench raster` (GPU ms of the
# forward, backward and pose backward at 300k and 1M Gaussians) for BASE and NEW, then the
# README's first command and a TUM sequence's first 37 frames for PREV and NEW (ATE, PSNR,
# mIoU, FPS from metrics.json), two runs each so the spread shows the run-to-run noise.
#   scripts/bench-house.sh BASE_XGS NEW_XGS PREV_XGS TUM_SEQ
set -euo pipefail
[ $# -eq 4 ] || { echo "usage: $0 BASE_XGS NEW_XGS PREV_XGS TUM_SEQ" >&2; exit 2; }
declare -A bin=([base]=$1 [new]=$2 [prev]=$3)
seq=$4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"${bin[new]}" info 2>&1 | head -4
raster=(bench raster --sizes 300000,1000000 --channels 0,16 --strides 4 --tiles 16)
for rep in 1 2 3; do
  for b in base new; do
    echo "== bench raster $b (rep $rep)"
    "${bin[$b]}" "${raster[@]}" 2>&1 | grep -v "^xgs bench\|^image\|^Renders\|^gpu =\|per tile side"
  done
done
metrics() {
  python3 -c "
import json, sys
m = json.load(open(sys.argv[1]))
keys = ['ate_rmse_m', 'psnr', 'nonkeyframe_psnr', 'semantic_miou', 'fps', 'frames', 'keyframes', 'gaussians']
print('  ', {k: m[k] for k in keys if k in m})" "$1/metrics.json"
}
for rep in 1 2; do
  for b in prev new; do
    echo "== README demo $b (rep $rep)"
    "${bin[$b]}" run --out "$work/demo-$b-$rep" --quiet
    metrics "$work/demo-$b-$rep"
    echo "== $(basename "$seq") 37 frames $b (rep $rep)"
    "${bin[$b]}" run "$seq" --max-frames 37 --out "$work/tum-$b-$rep" --quiet
    metrics "$work/tum-$b-$rep"
  done
done
