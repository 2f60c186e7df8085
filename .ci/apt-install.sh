#!/usr/bin/env bash
# Install Debian packages for the project's set-up: apt-get as root, through sudo otherwise, or
# a one-line error saying what to run. Usage: apt-install.sh "why" PACKAGE...
set -euo pipefail
why="$1"; shift
echo "installing $* ($why)" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
        echo "error: $why, and this user cannot install packages; run: apt-get install $*" >&2
        exit 1
    fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get install -y -qq "$@" >/dev/null 2>&1 || { $SUDO apt-get update -qq && $SUDO apt-get install -y -qq "$@" >/dev/null; }
