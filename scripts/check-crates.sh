#!/usr/bin/env bash
# What a Rust user of xgs meets, checked the way CI checks it: API docs without warnings, both
# library crates packaged, the examples on tiny inputs, and a crate outside this workspace
# (tests/consumer) building from the packaged crates and rendering.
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

step "cargo package (each crate's .crate file, built below as a user's crate would)"
# `cargo package`'s own verification builds each crate alone, with its own feature set, and so
# compiles wgpu and naga twice more (~3.5 minutes on 2 cores). Instead the packages are
# unpacked and the outside crate (tests/consumer) is built against them: that compiles both
# from their .crate files alone, with the features a user's crate resolves, reusing the
# dependencies the tests built.
timed cargo package --locked --allow-dirty --no-verify -p xgs-raster -p xgs-core
pkg="$work/packages"
mkdir -p "$pkg"
for c in xgs-raster xgs-core; do
  # The shaders must travel inside the raster crate; tests/ stays behind (workspace-only).
  list=$(cargo package --locked --allow-dirty --list -p "$c")
  [ "$c" != xgs-raster ] || echo "$list" | grep -qx 'shaders/project.wgsl' \
    || { echo "check-crates: xgs-raster's package lacks shaders/project.wgsl" >&2; exit 1; }
  tar -xzf "${CARGO_TARGET_DIR:-$root/target}/package/$c-0.1.0.crate" -C "$pkg"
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

step "a crate outside the workspace (tests/consumer), on the packaged crates"
# A copy of tests/consumer whose dependencies are the unpacked packages: a packaged xgs-core
# names xgs-raster by version only, so the registry name is patched to the unpacked package.
consumer="$work/consumer"
cp -r tests/consumer "$consumer"
rm -rf "$consumer/target"
sed -i "s|path = \"../../crates/xgs-raster\"|path = \"$pkg/xgs-raster-0.1.0\"|; s|path = \"../../crates/xgs-core\"|path = \"$pkg/xgs-core-0.1.0\"|" \
  "$consumer/Cargo.toml"
grep -q "$pkg/xgs-core-0.1.0" "$consumer/Cargo.toml" \
  || { echo "check-crates: could not point the consumer at the packages" >&2; exit 1; }
cat >> "$consumer/Cargo.toml" <<TOML

[patch.crates-io]
xgs-raster = { path = "$pkg/xgs-raster-0.1.0" }
TOML
# Its own workspace would default to its own target folder: point it at the workspace's.
CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}" \
  timed cargo run --locked -q --manifest-path "$consumer/Cargo.toml" "${profile[@]}" -- "$work/consumer.png"
test -s "$work/consumer.png"
step "all passed"
