#!/usr/bin/env bash
# Installs what the project needs on a fresh Debian machine, and nothing twice.
#
#   bash scripts/setup.sh              # everything scripts/test.sh needs
#   bash scripts/setup.sh experiment   # only what the main job builds with
#
# For every command, the Debian packages of scripts/apt-packages.txt that are missing.
# For the tests, also:
#   - those of scripts/apt-packages-test.txt (the importers, the networked tests, the
#     win64 toolchain and Wine);
#   - the Python virtual environment .venv with tests/python/requirements.txt
#     (re-installed only when that file changes);
#   - the cargo tools the tests and the FMU packaging use.
# Safe to run any number of times; needs no standard input.
set -euo pipefail
cd "$(dirname "$0")/.."

case "${1:-test}" in
  test) lists=(scripts/apt-packages.txt scripts/apt-packages-test.txt) ;;
  experiment) lists=(scripts/apt-packages.txt) ;;
  *)
    echo "setup: unknown job '$1' (give nothing for the tests, or 'experiment' for the main job)" >&2
    exit 2
    ;;
esac

export DEBIAN_FRONTEND=noninteractive

# --- Debian packages -------------------------------------------------------
mapfile -t wanted < <(cat "${lists[@]}" | grep -v '^\s*#' | tr -s ' \t' '\n' | grep -v '^$')
missing=()
# python3-venv only where the tests' python3 on PATH cannot make a virtual environment.
if [ "${1:-test}" = test ] && ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  wanted+=(python3-venv)
fi
# An entry is a package name, or name=version for a package pinned to that version.
for entry in "${wanted[@]}"; do
  pkg=${entry%%=*}
  want_version=${entry#"$pkg"}
  want_version=${want_version#=}
  have=$(dpkg-query -W -f='${Status} ${Version}' "$pkg" 2>/dev/null || true)
  case "$have" in
    "install ok installed ${want_version:-}"*) ;;
    *) missing+=("$entry") ;;
  esac
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq </dev/null
  $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" </dev/null
fi

# The main job needs nothing more.
if [ "${1:-test}" = experiment ]; then
  exit 0
fi

# The win64 FMUs (scripts/cargo-win64) build std from source with Debian's rustc-web,
# which Debian updates through bookworm's security and updates suites (so it cannot be
# pinned to one version): any 1.96 or later builds them.
web=$(/usr/bin/rustc --version 2>/dev/null | sed -n 's/^rustc 1\.\([0-9]*\)\..*/\1/p')
if [ -z "$web" ] || [ "$web" -lt 96 ]; then
  echo "setup: Debian's /usr/bin/rustc is $(/usr/bin/rustc --version 2>/dev/null || echo missing); the win64 build needs rustc-web 1.96 or later" >&2
  exit 1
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
