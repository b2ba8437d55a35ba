#!/usr/bin/env bash
# What the live viewer costs a run: `xgs run` over one sequence with and without --view (a
# client attached to the event stream, so every update is read back, encoded and sent), RUNS
# times each, alternating; prints each run's FPS (metrics.json) and the ratio of the means.
#   scripts/bench-view.sh [SEQ] [-- extra xgs run flags]
# SEQ defaults to a 96×72, 40-frame synthetic scene written to a temporary folder. XGS picks
# the binary (default: target/release/xgs, else target/debug/xgs), RUNS the repetitions (3).
set -euo pipefail
cd "$(dirname "$0")/.."
xgs=${XGS:-}
if [ -z "$xgs" ]; then
  for c in target/release/xgs target/debug/xgs "${CARGO_TARGET_DIR:-target}/release/xgs" "${CARGO_TARGET_DIR:-target}/debug/xgs"; do
    [ -x "$c" ] && { xgs=$c; break; }
  done
fi
[ -n "$xgs" ] || { echo "bench-view: no xgs binary; cargo build --release -p xgs-cli first" >&2; exit 1; }
runs=${RUNS:-3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seq=""
if [ $# -gt 0 ] && [ "$1" != "--" ]; then seq=$1; shift; fi
[ "${1:-}" = "--" ] && shift
if [ -z "$seq" ]; then
  seq=$work/seq
  "$xgs" synth --out "$seq" --frames 40 >/dev/null
fi
fps() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["fps"])' "$1/metrics.json"; }
plain=() view=()
for i in $(seq 1 "$runs"); do
  out=$work/plain$i
  "$xgs" run "$seq" --out "$out" --quiet --no-semantics "$@" >/dev/null
  plain+=("$(fps "$out")")
  out=$work/view$i
  log=$work/view$i.log
  "$xgs" run "$seq" --out "$out" --quiet --no-semantics --view --view-wait --port 0 "$@" >"$log" 2>&1 &
  pid=$!
  url=""
  for _ in $(seq 1 200); do
    url=$(grep -o 'http://[0-9.:]*/' "$log" | head -1 || true)
    [ -n "$url" ] && break
    sleep 0.1
  done
  [ -n "$url" ] || { cat "$log" >&2; kill "$pid"; exit 1; }
  # The client: reads the stream (and so every update is produced) until the run ends.
  curl -sN "${url}_xgs/events" >/dev/null &
  client=$!
  wait "$pid"
  kill "$client" 2>/dev/null || true
  view+=("$(fps "$out")")
  echo "run $i: FPS ${plain[-1]} without --view, ${view[-1]} with"
done
python3 - "${plain[*]}" "${view[*]}" <<'EOF'
import sys
p = [float(x) for x in sys.argv[1].split()]
v = [float(x) for x in sys.argv[2].split()]
mp, mv = sum(p) / len(p), sum(v) / len(v)
print(f"mean FPS: {mp:.3f} without --view, {mv:.3f} with; with/without = {mv / mp:.3f}")
EOF
