#!/usr/bin/env bash
# Install the Debian packages madview needs for headless GL, when they are missing.
# Root: apt-get installs them. Not root: one clear message naming them, and carry on
# (tests that need GL will then say which library is missing).
set -u
missing=()
for p in "$@"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null 2>&1; then
  echo "madview: please install these system packages for headless OpenGL: ${missing[*]}" >&2
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "madview: missing Debian packages: ${missing[*]}" >&2
  echo "madview: run as root:  apt-get install -y ${missing[*]}" >&2
  exit 0
fi
echo "madview: installing ${missing[*]} with apt-get"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >/dev/null && apt-get install -y -qq "${missing[@]}" >/dev/null \
  || { echo "madview: apt-get install ${missing[*]} failed" >&2; exit 1; }
