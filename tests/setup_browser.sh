#!/usr/bin/env bash
# The browser the studio's tests drive (tests/test_studio.py): Debian's chromium, driven by
# Playwright for Python (Playwright's own browser download is not used). Installed with apt-get
# where this runs as root (as CI does); elsewhere it says how. Under CI=true a browser that
# cannot be had fails this script, so the browser tests never skip silently there.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ]; then
    exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "tests/setup_browser.sh: installing chromium with apt-get (for tests/test_studio.py)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq chromium >/dev/null
    command -v chromium >/dev/null 2>&1 && exit 0
fi
echo "tests/setup_browser.sh: no chromium; install it (Debian: apt-get install chromium) or set SYNTH_CHROMIUM" \
     "to a Chromium binary; the browser tests of tests/test_studio.py need it" >&2
if [ "${CI:-}" = "true" ]; then
    exit 1
fi
exit 0
