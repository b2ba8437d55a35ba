#!/usr/bin/env bash
# Installs what xgs needs beyond a Rust toolchain, idempotently: a Vulkan loader and Mesa's
# drivers (lavapipe runs the GPU kernels on the CPU where there is no GPU).
#   --test  also what the test suite uses: headless Chromium (report.html check) and Python's
#           plyfile (map.ply check). Tests that need them fail, never skip, without them.
set -euo pipefail
test_deps=0
for a in "$@"; do
  case "$a" in
    --test) test_deps=1 ;;
    -h|--help) sed -n '2,5p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "setup: unknown option $a (use --test or nothing)" >&2; exit 2 ;;
  esac
done
pkgs=(mesa-vulkan-drivers libvulkan1)
if [ "$test_deps" -eq 1 ]; then
  pkgs+=(chromium)
  # python3/pip may come from elsewhere (pyenv, a venv): install Debian's only when absent.
  command -v python3 >/dev/null || pkgs+=(python3)
  python3 -m pip --version >/dev/null 2>&1 || pkgs+=(python3-pip)
fi
need=()
for p in "${pkgs[@]}"; do
  dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need[@]}"
fi
if [ "$test_deps" -eq 1 ] && ! python3 -c 'import plyfile' 2>/dev/null; then
  # Debian's system Python refuses pip installs without the override (PEP 668).
  python3 -m pip install --quiet plyfile 2>/dev/null \
    || python3 -m pip install --quiet --break-system-packages plyfile
fi
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust from https://rustup.rs" >&2; exit 1; }
