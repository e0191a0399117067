#!/bin/sh
# Install a lock file's pinned packages into a venv from a wheel cache kept outside the clone,
# fetching from the registry (and building, for the few source-only packages) only the wheels
# the cache lacks. pip's own HTTP cache keeps nothing here, as the registry serves its files
# without the headers that cache needs, so without this every fresh clone downloads its
# ~600 MB of wheels again.
#
#   sh scripts/install-locked.sh VENV LOCK [BUILD_CONSTRAINTS]
#
# The lock's own pip is installed first (it may pin one newer than the venv's, which
# --build-constraint needs). BABBLELAB_WHEEL_CACHE names the cache (default
# ~/.cache/babblelab/wheels); deleting it is always safe.
set -eu

venv=$1
lock=$2
build_constraints=${3:-}
cache=${BABBLELAB_WHEEL_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/babblelab/wheels}
mkdir -p "$cache"

pip() { "$venv/bin/pip" --quiet --disable-pip-version-check "$@"; }

# Wheels are made in a private folder and renamed into the cache one by one, so another
# install reading the cache at the same time never sees half a file.
fill_cache() {
    incoming=$(mktemp -d "$cache/.incoming-XXXXXX")
    if ! pip wheel --find-links "$cache" --wheel-dir "$incoming" "$@"; then
        rm -rf "$incoming"
        return 1
    fi
    for wheel in "$incoming"/*.whl; do
        [ -e "$cache/${wheel##*/}" ] || mv "$wheel" "$cache/"
    done
    rm -rf "$incoming"
}

# From the cache alone when it has every wheel (nothing is installed if one is missing).
install_cached() {
    pip install --no-index --find-links "$cache" "$@" 2>/dev/null || { fill_cache "$@" && pip install --no-index --find-links "$cache" "$@"; }
}

pinned_pip=$(grep '^pip==' "$lock" || true)
if [ -n "$pinned_pip" ]; then
    install_cached "$pinned_pip"
fi
if [ -n "$build_constraints" ]; then
    install_cached --build-constraint "$build_constraints" -r "$lock"
else
    install_cached -r "$lock"
fi
