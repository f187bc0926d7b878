#!/usr/bin/env bash
# Every test: formatting, lints, the Rust tests of the workspace, and the Python
# tests in tests/python. Installs what is missing first (scripts/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
# Each stage's heading says how long the run has taken so far (bash's SECONDS).
stage() { printf '== [%dm%02ds] %s\n' $((SECONDS / 60)) $((SECONDS % 60)) "$*"; }
stage "set-up (scripts/setup.sh)"
bash scripts/setup.sh

stage "cargo fmt --check"
cargo fmt --all -- --check
stage "cargo machete (no unused dependency)"
cargo machete
stage "cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
# The tests run in release: the programs the Python tests start are release builds
# too, so the workspace is compiled once for both (zenoh and iceoryx2 are large).
stage "cargo test --release"
cargo test --workspace --release --locked
stage "cargo doc"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked -q

# The programs the Python tests run are the ones `cargo test --release` built for the
# packages' integration tests (target/release/pendubot, pendubot-adrc-service, ...):
# with every client feature, and with the features of the whole workspace's test
# build. A separate `cargo build -p pendubot-cli -p service-programs` would unify the
# features differently and compile zenoh and its dependents again (9 minutes).
export ADRC_BIN_DIR="${CARGO_TARGET_DIR:-target}/release"
for program in pendubot pendubot-adrc-service; do
  if [ ! -x "$ADRC_BIN_DIR/$program" ]; then
    echo "test.sh: $ADRC_BIN_DIR/$program is missing after cargo test --release" >&2
    exit 1
  fi
done
stage "FMUs: target/fmu/*.fmu with linux64 and win64 binaries (the Python tests load them)"
cargo run --release --locked -q -p fmu-package

stage "win64: the FMUs' own tests (conformance, hostile input, ...) on the packaged DLLs, under Wine"
target="${CARGO_TARGET_DIR:-target}"
unpacked="$target/win64/unpacked-fmus"
rm -rf "$unpacked"
for model in PendubotADRC PendubotPlant PendubotPushes; do
  python3 -m zipfile -e "$target/fmu/$model.fmu" "$unpacked/$model"
done
PENDUBOT_UNPACKED_FMUS="$(cd "$unpacked" && pwd)" bash scripts/cargo-win64 test --release --locked -p fmu-adrc -p fmu-plant -p fmu-pushes
stage "win64 and linux64: the programs tests/python/test_win64.py runs on both (under Wine for win64)"
for cargo_for in "cargo" "bash scripts/cargo-win64"; do
  $cargo_for build --release --locked -q -p fmu-import --example replay -p plant --example trig_bits
  $cargo_for build --release --locked -q -p fmi-crate-importer --features importer
done

stage "pytest tests/python"
set +e
.venv/bin/python -m pytest -q tests/python
status=$?
set -e
stage "done (pytest's exit status: $status)"
# pytest exits 5 when it collects no test: that is a failure here too.
exit $status
