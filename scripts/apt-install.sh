#!/bin/sh
# Install those of the named Debian packages that are missing:
#   sh scripts/apt-install.sh PACKAGE...
# `make test` prepares its parts in parallel, and apt refuses a second caller while another holds
# its lock, so each caller waits for this script's own lock first. The package lists are fetched
# (apt-get update) only when they cannot serve the install, as on a fresh machine that has none:
# once for all callers, not once each.
set -eu

missing_of() {
    for package in "$@"; do
        dpkg -s "$package" >/dev/null 2>&1 || printf '%s ' "$package"
    done
}

[ -n "$(missing_of "$@")" ] || exit 0
exec 9>"${TMPDIR:-/tmp}/babblelab-apt.lock"  # /tmp exists on every machine; /var/lock not in every container
flock 9
missing=$(missing_of "$@")  # another caller may have installed them while this one waited
[ -n "$missing" ] || exit 0
export DEBIAN_FRONTEND=noninteractive
# shellcheck disable=SC2086  # one word per package
apt-get install -y -qq $missing >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq $missing >/dev/null; }
