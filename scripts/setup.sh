#!/usr/bin/env bash
# Installs what xgs needs beyond a Rust toolchain, idempotently: a Vulkan loader and Mesa's
# drivers (lavapipe runs the GPU kernels on the CPU where there is no GPU).
set -euo pipefail
need=()
for p in mesa-vulkan-drivers libvulkan1; do
  dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust from https://rustup.rs" >&2; exit 1; }
