#!/usr/bin/env bash
# Open3D's wheel links libusb-1.0.so.0, which a bare Debian machine lacks (package libusb-1.0-0).
# Install it only when the dynamic linker cannot find it; a no-op otherwise.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libusb-1\.0\.so\.0'; then
    exit 0
fi
echo "installing libusb-1.0-0 (needed by open3d)" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
        echo "error: libusb-1.0.so.0 is missing and this user cannot install it; run: apt-get install libusb-1.0-0" >&2
        exit 1
    fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null
