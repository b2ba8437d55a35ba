#!/usr/bin/env bash
# What a Rust user of xgs meets, checked the way CI checks it: API docs without warnings, both
# library crates packaged (and built from the package), the examples on tiny inputs, and a crate
# outside this workspace that depends on xgs by path (tests/consumer) building and rendering.
# Needs a Vulkan adapter (lavapipe is enough).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
step() { echo "check-crates: $*"; }
# Scratch space, removed at the end. The packaged and outside crates build into the
# workspace's target folder with the workspace's dev profile (a crate built on its own does
# not read the workspace's `[profile]`, so it is passed here): they reuse the dependencies the
# tests compiled instead of compiling wgpu and naga again.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
profile=(
  --config 'profile.dev.opt-level=1'
  --config 'profile.dev.debug="line-tables-only"'
  --config 'profile.dev.package."*".opt-level=2'
  --config 'profile.dev.package."*".debug=false'
)
timed() {
  local start=$SECONDS
  "$@"
  echo "check-crates: ($((SECONDS - start)) s)"
}

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" timed cargo doc --locked --no-deps -p xgs-raster -p xgs-core

step "cargo package (verified: each crate builds from its .crate file alone)"
# Verification unpacks xgs-raster from a temporary local registry into
# $CARGO_HOME/registry/src/-<hash>/ and never unpacks a name and version it already has there:
# on a machine that ran this before, the earlier xgs-raster 0.1.0 would be built instead of
# this tree's. Local registries only (their folder names start with '-').
rm -rf "${CARGO_HOME:-$HOME/.cargo}"/registry/src/-*/xgs-raster-* \
  "${CARGO_HOME:-$HOME/.cargo}"/registry/src/-*/xgs-core-*
# Nor does it rebuild a registry crate it has built: drop what an earlier verification built
# from such a copy (its dep-info names the registry source), or it links the old library.
deps="${CARGO_TARGET_DIR:-$root/target}/debug/deps"
for d in "$deps"/xgs_raster-*.d "$deps"/xgs_core-*.d; do
  [ -e "$d" ] && grep -q 'registry/src/-' "$d" || continue
  unit=$(basename "$d" .d)
  rm -rf "$deps/../.fingerprint/${unit//_/-}" "$deps"/*"$unit"*
done
timed cargo package --locked --allow-dirty -p xgs-raster -p xgs-core "${profile[@]}"
for c in xgs-raster xgs-core; do
  # The shaders must travel inside the raster crate; tests/ stays behind (workspace-only).
  list=$(cargo package --locked --allow-dirty --list -p "$c")
  [ "$c" != xgs-raster ] || echo "$list" | grep -qx 'shaders/project.wgsl' \
    || { echo "check-crates: xgs-raster's package lacks shaders/project.wgsl" >&2; exit 1; }
done

step "examples"
# `cargo test --workspace` builds the examples and the xgs binary with the workspace's unified
# features; `cargo run -p …` would resolve another feature set and rebuild wgpu and naga.
timed cargo test --workspace --locked --no-run -q
bin="${CARGO_TARGET_DIR:-$root/target}/debug"
# Falls back to `cargo run` (slower, correct) should the built example not be where expected.
example() {
  local name=$1; shift
  if [ -x "$bin/examples/$name" ]; then "$bin/examples/$name" "$@"
  else cargo run --locked -q -p xgs-core --example "$name" -- "$@"; fi
}
xgs() {
  if [ -x "$bin/xgs" ]; then "$bin/xgs" "$@"; else cargo run --locked -q -p xgs-cli -- "$@"; fi
}
xgs synth --out "$work/seq" --frames 4 --width 48 --height 36
# A doctest-sized configuration: lavapipe on 2 cores, not a benchmark.
cat > "$work/tiny.toml" <<'TOML'
color_refinement_iterations = 0
[tracking]
iterations = 20
[mapping]
iterations = 20
initial_iterations = 60
TOML
example run_tum "$work/seq" "$work/map.ply" 4 "$work/tiny.toml"
test -s "$work/map.ply"
example render_ply "$work/map.ply" "$work/view.png" 48 36
test -s "$work/view.png"
traj="$root/../shared/data/trajectories"
example eval_trajectory \
  "$traj/fr2_desk_groundtruth.txt" "$traj/fr2_desk_ORB.txt"

step "a crate outside the workspace (tests/consumer)"
# Its own workspace would default to tests/consumer/target: point it at the workspace's.
CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}" \
  timed cargo run --locked -q --manifest-path tests/consumer/Cargo.toml "${profile[@]}" -- "$work/consumer.png"
test -s "$work/consumer.png"
step "all passed"
