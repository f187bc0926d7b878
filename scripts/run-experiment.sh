#!/usr/bin/env bash
# The main job: the paper's experiment with the bundled plant and the in-process
# controller, plots and a metrics summary in out/paper. Extra arguments go to
# `pendubot run` (e.g. --duration 10, --config my.toml, --out DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh experiment
# Without the service clients (pendubot-cli's feature `service`, zenoh and iceoryx2),
# which this job does not use: the first build is much shorter. This target/release/
# pendubot has no --controller zenoh|iceoryx2; `cargo build --release -p pendubot-cli`
# (or scripts/test.sh's cargo test) builds the one with them.
cargo run --release --locked -q -p pendubot-cli --no-default-features --bin pendubot -- run "$@"
