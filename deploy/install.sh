#!/usr/bin/env bash
# Installs what gridleap needs on Debian 12, only what is missing.
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build pkg-config git python3 python3-pip python3-venv
  libvulkan-dev mesa-vulkan-drivers vulkan-validationlayers glslang-tools libglm-dev
  libopenexr-dev liblz4-dev libzstd-dev zlib1g-dev libtiff-dev libnifti2-dev libteem-dev
  libcli11-dev libboost1.81-dev nlohmann-json3-dev libvalijson-dev libturbojpeg0-dev
  libspng-dev libzip-dev libgtest-dev libssl-dev libblosc-dev libcurl4-openssl-dev nginx-light unzip clang
  libclang-rt-14-dev
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "deploy/install.sh: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
