#!/usr/bin/env bash
# Every test: formatting, lints, the Rust tests of the workspace, and the Python
# tests in tests/python. Installs what is missing first (scripts/setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo machete (no unused dependency)"
cargo machete
echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked -- -D warnings
# The tests run in release: the programs the Python tests start are release builds
# too, so the workspace is compiled once for both (zenoh and iceoryx2 are large).
echo "== cargo test --release"
cargo test --workspace --release --locked
echo "== cargo doc"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked -q

echo "== release build of the programs the Python tests run (pendubot, pendubot-adrc-service)"
cargo build --release --locked -p pendubot-cli -p service-programs
export ADRC_BIN_DIR="${CARGO_TARGET_DIR:-target}/release"
echo "== FMUs: target/fmu/*.fmu (the Python tests load them)"
cargo run --release --locked -q -p fmu-package

echo "== pytest tests/python"
set +e
.venv/bin/python -m pytest -q tests/python
status=$?
set -e
# pytest exits 5 when it collects no test: that is a failure here too.
exit $status
