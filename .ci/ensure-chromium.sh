#!/usr/bin/env bash
# Debian's Chromium for the real-browser checks (make arena, the viewer tests of make test). A no-op when it is installed.
# Playwright's own browser download does not work on a closed network: the Debian package does.
set -euo pipefail
if [ -x /usr/bin/chromium ]; then
    exit 0
fi
exec bash "$(dirname "$0")/apt-install.sh" "/usr/bin/chromium is missing and the headless browser checks need it" chromium
