#!/usr/bin/env bash
# Everything a fresh Debian 12 machine needs: the Debian packages, then the build.
set -euo pipefail
cd "$(dirname "$0")"
bash ./install_deps.sh
bash ./build.sh "$@"
