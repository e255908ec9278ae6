#!/usr/bin/env bash
# Installs what attitude-nmpc needs on a fresh Debian machine (run as root, or with sudo):
# the Debian packages for the Ipopt backend, the Cortex-M4F cross build and QEMU, then the
# Python package itself (editable) with its test extras, at the versions of constraints.txt
# (those CI was green with; scripts/refresh_constraints.py says how to move them).
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
DEBIAN_PACKAGES=(cmake pkg-config valgrind coinor-libipopt-dev gcc-arm-none-eabi
                 libnewlib-arm-none-eabi qemu-system-arm)
missing=()
for p in "${DEBIAN_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

echo "setup: installing attitude-nmpc (editable, with test extras, pinned by constraints.txt)"
python3 -m pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test]'
