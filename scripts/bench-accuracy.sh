#!/usr/bin/env bash
# Accuracy at speed: the default (parallel, bounded lag), `--sequential` and the Adam tracker
# on every sequence below, one table of ATE with the default's ratios to the other two, lost
# frames, the time tracking waited for mapping and the lag it tracked at.
#
#   scripts/bench-accuracy.sh XGS OUT [FR1_FOLDER] [BASE_XGS]
#
# XGS: the binary to measure; OUT: a scratch folder (every run's metrics.json stays there);
# FR1_FOLDER: TUM fr1/xyz (default ../shared/data/tum_fr1_xyz); BASE_XGS: an earlier build,
# whose default run is added as a column (same machine, same run: the only fair comparison).
# Sequences: fr1/xyz 30 frames at 80×60 and 160×120, every 3rd frame at 80×60 (a 10 FPS
# camera), the synthetic room (arc) and the synthetic sweep (yaw/roll at handheld rates),
# 30 frames at 80×60 each. Colour refinement is off (it does not move poses) and the CPU
# profile is forced on CPU adapters (a --config would otherwise turn `auto` into `gpu`).
# Extra `xgs run` flags for every run: XGS_RUN_FLAGS (e.g. "--adapter llvmpipe"); ACC_RUNS
# the trackers to run (default: "default sequential adam").
set -u
X=$1 T=$2 S=${3:-"$(dirname "$0")/../../shared/data/tum_fr1_xyz"} B=${4:-}
mkdir -p "$T"
T=$(cd "$T" && pwd)
profile=gpu
"$X" info 2>&1 | grep -qiE 'llvmpipe|lavapipe|cpu' && profile=cpu
"$X" info 2>&1 | head -3
echo "profile: $profile; started $(date -u +%FT%TZ)"
printf '[tracking]\nmethod = "adam"\n' >"$T/adam.toml"
"$X" synth --out "$T/room" --frames 30 --width 80 --height 60 >/dev/null
"$X" synth --out "$T/sweep" --frames 30 --width 80 --height 60 --motion sweep >/dev/null

# name | sequence | flags
seqs=(
  "fr1-80x60|$S|--max-frames 30 --downscale 8"
  "fr1-160x120|$S|--max-frames 30 --downscale 4"
  "fr1-80x60-stride3|$S|--max-frames 12 --stride 3 --downscale 8"
  "room-80x60|$T/room|"
  "sweep-80x60|$T/sweep|"
)
run() { # out bin seq flags...
  local o=$1 bin=$2 seq=$3; shift 3
  local t0=$SECONDS
  # shellcheck disable=SC2086
  "$bin" run "$seq" --out "$o" --force --quiet --refine 0 --profile "$profile" \
    ${XGS_RUN_FLAGS:-} "$@" >"$o.log" 2>&1 || { echo "FAILED: $o (see $o.log)"; tail -3 "$o.log"; }
  echo $((SECONDS - t0)) >"$o.wall"
}
# ACC_RUNS picks the trackers to (re)run, e.g. "default" after a change that only moves it.
runs=${ACC_RUNS:-default sequential adam}
for entry in "${seqs[@]}"; do
  IFS='|' read -r name seq flags <<<"$entry"
  for r in $runs; do
    case $r in
      # shellcheck disable=SC2086
      default) run "$T/$name.default" "$X" "$seq" $flags ;;
      # shellcheck disable=SC2086
      sequential) run "$T/$name.sequential" "$X" "$seq" $flags --sequential ;;
      # shellcheck disable=SC2086
      adam) run "$T/$name.adam" "$X" "$seq" $flags --config "$T/adam.toml" ;;
    esac
  done
  if [ -n "$B" ]; then
    # shellcheck disable=SC2086
    run "$T/$name.base" "$B" "$seq" $flags
  fi
done
python3 - "$T" "$B" "${seqs[@]}" <<'PY'
import json, os, sys
t, base, seqs = sys.argv[1], sys.argv[2], sys.argv[3:]
def load(p):
    try:
        return json.load(open(p + "/metrics.json"))
    except Exception:
        return None
def wall(p):
    try:
        return int(open(p + ".wall").read())
    except Exception:
        return None
def cm(m):
    return m["ate_rmse_m"] * 100 if m and m.get("ate_rmse_m") is not None else None
f = lambda v, n=2: "n/a" if v is None else ("%." + str(n) + "f") % v
head = "| sequence | default ATE cm | sequential | Adam | default / seq | default / Adam |"
head += " base default |" if base else ""
head += " lost (def/seq/Adam) | wait p50 / p95 ms | lag p95 it | wall s (def/seq/Adam) |"
print(head)
print("|" + "---|" * (head.count("|") - 1))
for e in seqs:
    name = e.split("|")[0]
    d, s, a = (load("%s/%s.%s" % (t, name, k)) for k in ("default", "sequential", "adam"))
    row = [name, f(cm(d)), f(cm(s)), f(cm(a)),
           f(cm(d) / cm(s)) if cm(d) and cm(s) else "n/a",
           f(cm(d) / cm(a)) if cm(d) and cm(a) else "n/a"]
    if base:
        row.append(f(cm(load("%s/%s.base" % (t, name)))))
    row.append("/".join(str(len(m["lost_frames"])) if m else "-" for m in (d, s, a)))
    w = (d or {}).get("wait_for_map_ms") or {}
    row.append("%s / %s" % (f(w.get("p50"), 0), f(w.get("p95"), 0)))
    lag = (d or {}).get("lag_iterations") or {}
    row.append(f(lag.get("p95"), 0))
    row.append("/".join(str(wall("%s/%s.%s" % (t, name, k))) for k in ("default", "sequential", "adam")))
    print("| " + " | ".join(row) + " |")
PY
echo "finished $(date -u +%FT%TZ)"
