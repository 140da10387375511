#!/usr/bin/env bash
# Installs the Debian 12 packages dage needs (idempotent; quiet when everything is present).
set -euo pipefail
PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config
  libeigen3-dev libceres-dev libopencv-dev libpcl-dev libcgal-dev
  libtorch-dev libopenblas-dev libdnnl-dev colmap python3-torch   # python3-torch: the checkpoint converter and its test
  libcli11-dev nlohmann-json3-dev libspdlog-dev libgtest-dev libbenchmark-dev libxxhash-dev libzip-dev
  libtinygltf-dev libexiv2-dev chromium libmatio-dev libvlfeat-dev   # chromium: the report test; matio: DTU .mat masks; vlfeat: affine-covariant SIFT
  clang-14 libclang-rt-14-dev   # libFuzzer + sanitizers for the fuzz targets
  slurm-wlm munge   # the one-node Slurm cluster of the slurm test tier (tests/slurm/one_node_cluster.sh)
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "setup: installing ${missing[*]}"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
