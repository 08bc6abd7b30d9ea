#!/usr/bin/env bash
# Installs every build and run dependency from Debian 12's registry; with
# CONSENSUS_TEST_DEPS=1 (tools/run-tests.sh) also what only the tests use. Idempotent.
set -euo pipefail
packages=(
  build-essential cmake git pkg-config
  libeigen3-dev libyaml-cpp-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  cyclonedds-dev cyclonedds-tools
  libmujoco-dev libqhull-dev
  python3 python3-matplotlib python3-numpy
  iproute2 procps openssh-client
  libssl-dev openssl clang-14 libclang-rt-14-dev
  python3-pandas slurm-client  # sweep tables; consensus-sweep --slurm submits with sbatch
  libzstd-dev libboost-dev
  libisal-dev  # run.mcap's CRC32s (Intel ISA-L: the zlib CRC, with the CPU's carry-less multiply)
)
# Daemons the tests start themselves, inside their own network namespaces (sshd for the SSH
# runs, a one-node Slurm cluster): the systems' own services are not used (in containers
# policy-rc.d keeps apt from starting them; on a host with systemd they may start and can be
# stopped: systemctl disable --now ssh munge slurmctld slurmd). Only for the tests, so that the
# paper run's set-up starts no daemon.
if [ "${CONSENSUS_TEST_DEPS:-0}" = 1 ]; then
  packages+=(openssh-server slurmctld slurmd munge)
  packages+=(python3-yaml)  # tests/test_examples.sh walks the shipped scenarios' keys
fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
# The tests' reference readers of run.mcap and of the live view come from npm (tests/js, pinned
# by its package-lock.json; never used by the product): Debian 12's nodejs (18) runs them.
if [ "${CONSENSUS_TEST_DEPS:-0}" = 1 ] && { ! command -v node >/dev/null || ! command -v npm >/dev/null; }; then
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends nodejs npm
fi
