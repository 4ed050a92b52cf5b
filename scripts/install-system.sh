#!/usr/bin/env bash
# Installs the Debian packages affordkb needs, only those that are missing (safe to run twice).
set -euo pipefail
pkgs=(
  swi-prolog-nox            # the Prolog engine the knowledge base is mirrored into
  libegl1 libgl1 libosmesa6 libglfw3 libgles2  # offscreen MuJoCo rendering on the CPU (EGL or OSMesa)
  chromium                  # headless browser for tests/api/test_docs_page.py (playwright drives /usr/bin/chromium)
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "installing Debian packages: ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
