#!/bin/sh
# Install the system packages the deployment tests need: the Prosody XMPP server.
#
# Quick and idempotent: when `prosody` and `prosodyctl` are on PATH it does nothing. Otherwise, as
# root, it installs the Debian package with apt-get (running `apt-get update` first when the package
# lists hold no candidate). Not root: it prints the command to run and exits with status 1.
# Prosody is only installed, never started or enabled as a service: the demo and the tests start
# their own from a generated config.
set -eu

if command -v prosody >/dev/null 2>&1 && command -v prosodyctl >/dev/null 2>&1; then
    exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
    echo "The Prosody XMPP server is missing. Install it as root:" >&2
    echo "    sudo apt-get update && sudo apt-get install -y --no-install-recommends prosody" >&2
    echo "(or your system's package of Prosody >= 0.12), then run the tests again." >&2
    exit 1
fi

if ! command -v apt-get >/dev/null 2>&1; then
    echo "The Prosody XMPP server is missing and this system has no apt-get;" >&2
    echo "install Prosody >= 0.12 with the system's package manager." >&2
    exit 1
fi

export DEBIAN_FRONTEND=noninteractive
# A fresh image often has empty package lists: update only then (it is the slow step).
if ! apt-cache policy prosody 2>/dev/null | grep -q 'Candidate: [0-9]'; then
    apt-get update -q
fi
# policy-rc.d answers 101 so the package does not start a system-wide server on install.
created_policy=0
if [ ! -e /usr/sbin/policy-rc.d ]; then
    printf '#!/bin/sh\nexit 101\n' > /usr/sbin/policy-rc.d
    chmod +x /usr/sbin/policy-rc.d
    created_policy=1
fi
status=0
apt-get install -y -q --no-install-recommends prosody || status=$?
if [ "$created_policy" -eq 1 ]; then
    rm -f /usr/sbin/policy-rc.d
fi
if [ "$status" -ne 0 ]; then
    echo "apt-get could not install prosody (status $status)" >&2
    exit "$status"
fi
command -v prosody >/dev/null 2>&1 && command -v prosodyctl >/dev/null 2>&1
