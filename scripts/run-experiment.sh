#!/usr/bin/env bash
# The main job: the paper's experiment with the bundled plant and the in-process
# controller, plots and a metrics summary in out/paper. Extra arguments go to
# `pendubot run` (e.g. --duration 10, --config my.toml, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo run --release --locked -q -p pendubot-cli --bin pendubot -- run "$@"
