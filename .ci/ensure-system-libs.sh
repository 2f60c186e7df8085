#!/usr/bin/env bash
# Open3D's wheel links libusb-1.0.so.0, which a bare Debian machine lacks (package libusb-1.0-0).
# Install it only when the dynamic linker cannot find it; a no-op otherwise.
set -euo pipefail
if ldconfig -p 2>/dev/null | grep -q 'libusb-1\.0\.so\.0'; then
    exit 0
fi
exec bash "$(dirname "$0")/apt-install.sh" "libusb-1.0.so.0 is missing and open3d needs it" libusb-1.0-0
