#!/usr/bin/env bash
# Map fidelity of this build against a baseline build, in one call: keyframe and non-keyframe
# PSNR/SSIM (over the pixels each image observes; "all" = every pixel, as builds that did not
# know about undistortion borders scored), non-keyframe PSNR at the ground-truth poses (pose vs
# map error), ATE, FPS, Gaussians, refinement and wall seconds. Usage (repo root):
#   scripts/bench-fidelity.sh NEW_XGS BASE_XGS FR1_FOLDER OUT [VARIANTS]
# VARIANTS: "cpu" (a CPU adapter: fr1/xyz at --downscale 4 = 160×120 and the synthetic scene at
# 320×240, 40 frames, CPU profile, each build twice), "ab" (default, a GPU: fr1/xyz 640×480
# and the synthetic scene with the levers toggled one at a time) or "diag" (config sweeps).
# Every run's metrics.json stays under OUT.
set -u
X=$1 B=$2 S=$3 T=$4 V=${5:-ab}
mkdir -p "$T"
summ() { python3 - "$@" <<'PY'
import json, sys
name, d = sys.argv[1], sys.argv[2]
try:
    m = json.load(open(d + "/metrics.json"))
except Exception as e:
    print("%-20s FAILED %s" % (name, e)); sys.exit(0)
f = lambda v, s=1.0, n=3: ("%." + str(n) + "f") % (v * s) if isinstance(v, (int, float)) else "n/a"
ph = dict((k, v) for k, v in m.get("phases_s", []))
print("%-20s FPS %6.2f ATE %s cm  kf %s/%s (all %s)  nkf %s/%s (all %s, at gt pose %s)  KF %d G %d  refine %ss  wall %ss" % (
    name, m["fps"], f(m.get("ate_rmse_m"), 100), f(m.get("psnr"), 1, 2), f(m.get("ssim")),
    f(m.get("psnr_all_pixels"), 1, 2), f(m.get("nonkeyframe_psnr"), 1, 2),
    f(m.get("nonkeyframe_ssim")), f(m.get("nonkeyframe_psnr_all_pixels"), 1, 2),
    f(m.get("nonkeyframe_psnr_at_gt_pose"), 1, 2), m["keyframes"],
    m["gaussians"], f(ph.get("refinement"), 1, 1), f(sum(ph.values()), 1, 1)))
PY
}
run() { # name binary sequence args...
    local name=$1 bin=$2; shift 2
    "$bin" run "$@" --out "$T/$name" --force --quiet >"$T/$name.log" 2>&1 || tail -3 "$T/$name.log"
    summ "$name" "$T/$name"
}
cfg() { printf "$1" >"$T/$2.toml"; echo "$T/$2.toml"; }
"$X" info 2>&1 | head -2
"$X" synth --out "$T/syn40" --frames 40 --width 320 --height 240 >/dev/null 2>&1
if [ "$V" = cpu ]; then
    # Interleaved (base, new, base, new) so a machine's drift hits both builds alike.
    for i in 1 2; do
        echo "== fr1/xyz at --downscale 4 (160x120), CPU profile, round $i"
        run fr1-160-base-$i "$B" "$S" --downscale 4
        run fr1-160-new-$i "$X" "$S" --downscale 4
    done
    for i in 1 2; do
        echo "== synthetic 320x240, 40 frames, CPU profile, round $i"
        run syn-base-$i "$B" "$T/syn40"
        run syn-new-$i "$X" "$T/syn40"
    done
elif [ "$V" = diag ]; then
    # Most decisive first: a call cut short still answers which levers pay.
    echo "== fr1/xyz 640x480 (37 frames), one lever at a time"
    run fr1-base "$B" "$S"
    run fr1-ba "$X" "$S" --config "$(cfg '[mapping]\nrefine_poses = true\n' ba)"
    run fr1-expo "$X" "$S" --config "$(cfg '[mapping]\nrefine_exposure = true\n' expo)"
    run fr1-densify "$X" "$S" --config "$(cfg '[mapping]\ndensify = true\n' dens)"
    run fr1-densify-1e-3 "$X" "$S" --config "$(cfg '[mapping]\ndensify = true\ndensify_grad_threshold = 1e-3\n' dens3)"
    run fr1-all "$X" "$S" --config "$(cfg '[mapping]\nrefine_poses = true\nrefine_exposure = true\ndensify = true\n' all)"
    run fr1-all-1e-3 "$X" "$S" --config "$(cfg '[mapping]\nrefine_poses = true\nrefine_exposure = true\ndensify = true\ndensify_grad_threshold = 1e-3\n' all3)"
    echo "== synthetic 320x240, 40 frames"
    run syn-base "$B" "$T/syn40"
    run syn-ba "$X" "$T/syn40" --config "$T/ba.toml"
    run syn-all "$X" "$T/syn40" --config "$T/all.toml"
    run syn-all-1e-3 "$X" "$T/syn40" --config "$T/all3.toml"
    echo "== fr1 more"
    run fr1-default "$X" "$S"
    run fr1-ba-expo "$X" "$S" --config "$(cfg '[mapping]\nrefine_poses = true\nrefine_exposure = true\n' baexpo)"
    run fr1-ds2-densify "$X" "$S" --config "$(cfg '[mapping]\ndensify = true\ninsert_downsample = 2\n' ds2d)"
    run fr1-refine0 "$X" "$S" --config "$(cfg 'color_refinement_iterations = 0\n' r0)"
    echo "== built-in scene (README's first command, 96x72, 24 frames)"
    run demo-base "$B"
    run demo-all "$X" --config "$T/all.toml"
    run syn-default "$X" "$T/syn40"
    run syn-expo "$X" "$T/syn40" --config "$T/expo.toml"
else
    # The levers one at a time against the defaults (each "no-X" turns one off) and all off.
    off='[mapping]\nrefine_poses = false\nrefine_exposure = false\ndensify = false\n'
    echo "== fr1/xyz 640x480 (37 frames)"
    run fr1-base "$B" "$S"
    run fr1-new "$X" "$S"
    run fr1-levers-off "$X" "$S" --config "$(cfg "$off" off)"
    run fr1-no-ba "$X" "$S" --config "$(cfg '[mapping]\nrefine_poses = false\n' noba)"
    run fr1-no-densify "$X" "$S" --config "$(cfg '[mapping]\ndensify = false\n' nodens)"
    run fr1-no-exposure "$X" "$S" --config "$(cfg '[mapping]\nrefine_exposure = false\n' noexpo)"
    run fr1-new-refine0 "$X" "$S" --config "$(cfg 'color_refinement_iterations = 0\n' r0)"
    echo "== synthetic 320x240, 40 frames"
    run syn-base "$B" "$T/syn40"
    run syn-new "$X" "$T/syn40"
    run syn-levers-off "$X" "$T/syn40" --config "$T/off.toml"
    echo "== built-in scene (README's first command, 96x72, 24 frames)"
    run demo-base "$B"
    run demo-new "$X"
fi
echo done
