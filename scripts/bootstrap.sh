#!/usr/bin/env bash
# Install every Debian 12 package layerscope needs to build, test and benchmark.
# Idempotent: packages already present are left as they are; safe to run again.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git ca-certificates
  libfftw3-dev libhdf5-dev hdf5-tools libeigen3-dev libgsl-dev libxrl-dev
  libtiff-dev libcli11-dev libtomlplusplus-dev libfmt-dev libspdlog-dev
  nettle-dev libxxhash-dev xxhash nlohmann-json3-dev googletest libgtest-dev libgmock-dev libbenchmark-dev zlib1g-dev
  libdeflate-dev
  libopencv-core-dev libopencv-imgproc-dev
  libplplot-dev plplot-driver-cairo libcairo2-dev fonts-dejavu-core libpng-dev
  python3-numpy python3-scipy python3-h5py python3-tifffile python3-xraylib
  python3-dev pybind11-dev python3-pytest python3-venv python3-pip
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "bootstrap: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  echo "bootstrap: need root to install: ${missing[*]}" >&2
  exit 1
fi
echo "bootstrap: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
