#!/usr/bin/env bash
# Installs what the project needs on a fresh Debian machine, and nothing twice:
#   - the Debian packages of scripts/apt-packages.txt that are missing;
#   - the Python virtual environment .venv with tests/python/requirements.txt
#     (re-installed only when that file changes);
#   - the cargo tools the tests and the FMU packaging use.
# Safe to run any number of times; needs no standard input.
set -euo pipefail
cd "$(dirname "$0")/.."

export DEBIAN_FRONTEND=noninteractive

# --- Debian packages -------------------------------------------------------
mapfile -t wanted < <(grep -v '^\s*#' scripts/apt-packages.txt | tr -s ' \t' '\n' | grep -v '^$')
missing=()
# python3-venv only where the python3 on PATH cannot make a virtual environment.
if ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  wanted+=(python3-venv)
fi
for pkg in "${wanted[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$pkg")
  fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq </dev/null
  $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null
fi

# --- Python virtual environment --------------------------------------------
venv=.venv
req=tests/python/requirements.txt
stamp=$venv/.requirements.sha256
want_hash=$(sha256sum "$req" | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating $venv"
  python3 -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want_hash" ]; then
  echo "setup: installing $req into $venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" </dev/null
  echo "$want_hash" > "$stamp"
fi

# --- cargo tools (crates.io, pinned) --------------------------------------
# cargo-machete: scripts/test.sh fails on a dependency no crate uses.
# cargo-zigbuild: fmu-package builds the FMUs' libraries for glibc 2.17 with zig
# (PyPI's ziglang, in the virtual environment above).
# zenohd: the zenoh router that service/programs/tests/netns.rs puts between the rig
# and the service; the same version as Cargo.lock's zenoh (a router of another
# version may not speak the same protocol).
install_cargo_tool() { # crate version binary
  if ! "$3" --version 2>/dev/null | grep -qF "$2"; then
    echo "setup: installing $1 $2"
    cargo install --quiet --locked "$1" --version "$2" </dev/null
  fi
}
install_cargo_tool cargo-machete 0.9.2 cargo-machete
install_cargo_tool cargo-zigbuild 0.25.0 cargo-zigbuild
install_cargo_tool zenohd 1.10.2 zenohd
