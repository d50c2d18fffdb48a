#!/usr/bin/env bash
# Make sure the system libraries that open3d's CPU wheel links against are present; install them with
# apt-get when they are missing (as root, or through sudo). Exits non-zero with a clear message otherwise.
set -euo pipefail

# shared library -> Debian package that provides it
declare -A PKG=(
  [libGL.so.1]=libgl1
  [libgomp.so.1]=libgomp1
  [libX11.so.6]=libx11-6
  [libudev.so.1]=libudev1
)

LDCONFIG=$(command -v ldconfig || echo /sbin/ldconfig)
missing=()
for lib in "${!PKG[@]}"; do
  "$LDCONFIG" -p 2>/dev/null | grep -q "${lib}" || missing+=("${PKG[$lib]}")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "semmap: open3d needs system libraries that are missing: ${missing[*]}" >&2
if ! command -v apt-get >/dev/null 2>&1; then
  echo "semmap: no apt-get here; install the equivalents of: ${missing[*]} with your package manager" >&2
  exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
    echo "semmap: not root and no password-less sudo; run: sudo apt-get install -y ${missing[*]}" >&2
    exit 1
  fi
fi
echo "semmap: installing ${missing[*]} with apt-get" >&2
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq || { echo "semmap: apt-get update failed; install ${missing[*]} by hand" >&2; exit 1; }
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" \
  || { echo "semmap: apt-get install ${missing[*]} failed; install them by hand" >&2; exit 1; }
