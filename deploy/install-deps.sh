#!/usr/bin/env bash
# Installs every Debian package that xsfarm's build, tests and tools need.
# Idempotent and non-interactive: safe to run on a fresh Debian 12 machine or again later.
set -euo pipefail

packages=(
    build-essential meson ninja-build pkg-config cmake
    libembree-dev libopenexr-dev libuv1-dev libcjson-dev libhttp-parser-dev
    libsqlite3-dev libpng-dev libassimp-dev libfftw3-dev libnanovdb-dev
    libopenvdb-tools libnanovdb-tools
    clang libclang-rt-14-dev clang-format
    sqlite3 curl python3 gnuplot-nox wrk
    systemd
    slurm-wlm munge
    chromium nodejs
)

if [ "$(id -u)" -ne 0 ]; then
    sudo=sudo
else
    sudo=
fi

missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$p")
    fi
done

if [ ${#missing[@]} -eq 0 ]; then
    echo "install-deps: all ${#packages[@]} packages already installed"
else
    echo "install-deps: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -q
    $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The web page's browser tests drive Debian's chromium with playwright-core from npm, pinned by
# tests/web/package-lock.json (never a browser download).
web="$(dirname "$0")/../tests/web"
# Debian's nodejs comes without npm (a separate package); a Node.js that bundles its own npm
# (nodesource) conflicts with Debian's npm package, so it is installed only when missing.
if ! command -v npm >/dev/null && [ "$(id -u)" -eq 0 ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q npm || echo "install-deps: npm could not be installed"
fi
if command -v npm >/dev/null && [ ! -d "$web/node_modules/playwright-core" ]; then
    (cd "$web" && npm ci --no-audit --no-fund) || echo "install-deps: npm ci in tests/web failed"
fi
