#!/bin/sh
# Install the system libraries skyfactor's Python dependencies need (open3d loads libusb-1.0 at import).
# As root it installs what is missing with apt-get; otherwise it prints the exact command to run.
set -eu
if ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
    exit 0
fi
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "skyfactor setup: installing libusb-1.0-0 (needed by open3d)"
    apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || {
        apt-get update -q >/dev/null && apt-get install -y -q libusb-1.0-0 >/dev/null
    }
else
    echo "skyfactor setup: open3d needs the system library libusb-1.0-0; install it with:" >&2
    echo "    sudo apt-get install -y libusb-1.0-0" >&2
    exit 1
fi
