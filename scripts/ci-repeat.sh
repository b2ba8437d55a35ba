#!/usr/bin/env bash
# Runs test binaries N times and prints, per test, how often it passed and, per metric, the spread
# of the values it printed: the check that finds a flaky test before CI does.
#   scripts/ci-repeat.sh N [TARGET[:FILTER]...]
# TARGET is a cargo test target of the workspace (perceiver_resume, cli_thinker, ...), FILTER an
# optional test-name filter; default: every test target that bounds a GPU-computed metric or
# compares two runs. A metric is a line a test prints as `metric: NAME = VALUE` (tests print
# them beside each bound they check). Each repetition runs the binary as `cargo test` does (its
# tests in parallel on every core), so timing-dependent failures show too. Knobs: OUT (folder
# for every run's log; default a temporary one), JOBS (binaries run at once; default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:?usage: scripts/ci-repeat.sh N [TARGET[:FILTER]...]}
shift
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(perceiver_accuracy perceiver_resume perceiver_semantic perceiver_schedule
             perceiver_tum perceiver_modes perceiver_layouts perceiver_lost perceiver_fidelity
             perceiver_truth cli_thinker)
fi
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
# Build every target once and find its executable (cargo prints them as JSON).
declare -A exe
for spec in "${targets[@]}"; do
    t=${spec%%:*}
    [ -n "${exe[$t]:-}" ] && continue
    path=$(cargo test --workspace --locked --no-run --test "$t" --message-format=json 2>/dev/null \
        | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["kind"] == ["test"]:
        print(m["executable"])' | tail -1)
    [ -n "$path" ] || { echo "ci-repeat: no test target $t" >&2; exit 2; }
    exe[$t]=$path
done
echo "ci-repeat: $n runs of ${targets[*]}; logs in $out"
for i in $(seq 1 "$n"); do
    for spec in "${targets[@]}"; do
        t=${spec%%:*}
        filter=""
        [[ $spec == *:* ]] && filter=${spec#*:}
        log="$out/${t}${filter:+-$filter}-$i.log"
        # Run from the crate folder, as cargo test does (tests find their data relative to it).
        dir=$(dirname "$(cargo locate-project --workspace --message-format plain)")
        case $t in perceiver_*|house) dir="$dir/crates/xgs-core" ;; cli_*) dir="$dir/crates/xgs-cli" ;; *) dir="$dir/crates/xgs-raster" ;; esac
        (cd "$dir" && "${exe[$t]}" $filter --nocapture >"$log" 2>&1) || true
        printf '.'
    done
done
echo
python3 - "$out" <<'PY'
import collections, glob, math, os, re, sys
out = sys.argv[1]
passed, ran = collections.Counter(), collections.Counter()
metrics = collections.defaultdict(list)
for path in sorted(glob.glob(os.path.join(out, "*.log"))):
    target = re.sub(r"-\d+\.log$", "", os.path.basename(path))
    for line in open(path, errors="replace"):
        m = re.match(r"^test (\S+) \.\.\. (ok|FAILED)", line)
        if m:
            key = f"{target}::{m.group(1)}"
            ran[key] += 1
            passed[key] += m.group(2) == "ok"
        m = re.search(r"metric: (\S+) = (-?[0-9.eE+-]+|NaN|inf)", line)
        if m:
            metrics[m.group(1)].append(float(m.group(2)))
print(f"{'test':<78} passed")
for k in sorted(ran):
    flag = "" if passed[k] == ran[k] else "   <-- FLAKY" if passed[k] else "   <-- FAILS"
    print(f"{k:<78} {passed[k]:>3}/{ran[k]}{flag}")
print(f"\n{'metric':<60} {'n':>3} {'mean':>10} {'sd':>10} {'min':>10} {'max':>10}")
for k in sorted(metrics):
    v = metrics[k]
    mean = sum(v) / len(v)
    sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else 0.0
    print(f"{k:<60} {len(v):>3} {mean:>10.5g} {sd:>10.3g} {min(v):>10.5g} {max(v):>10.5g}")
bad = [k for k in ran if passed[k] != ran[k]]
sys.exit(1 if bad else 0)
PY
