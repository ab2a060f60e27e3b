#!/usr/bin/env bash
# Installs the Debian packages interlock needs, and only those that are missing.
# Safe to run twice. Needs root or sudo.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libbullet-dev
  libeigen3-dev
  libhdf5-dev
  libgtest-dev
  libcli11-dev
  libtoml11-dev
  python3-numpy python3-scipy python3-matplotlib python3-h5py python3-meshio
)
if [[ "${INTERLOCK_VALIDATION_DEPS:-0}" == 1 ]]; then
  # LAMMPS: the third code with the paper's law (docs/lammps.md; it brings its MPI launcher)
  packages+=(snakemake lammps)
fi
if [[ "${INTERLOCK_BENCH_DEPS:-0}" == 1 ]]; then
  packages+=(yade)  # the peers of scripts/bench.sh, with LAMMPS
  [[ "${INTERLOCK_VALIDATION_DEPS:-0}" == 1 ]] || packages+=(lammps)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
