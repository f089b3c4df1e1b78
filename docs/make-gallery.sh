#!/usr/bin/env bash
# Regenerates the pictures of docs/gallery.md from the worked examples (issue 18).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin lunar-target
bin=target/release/lunar-target
out=docs/figures
$bin tli --epoch "2000-01-11T12:00:00 TDB" --altitude-km 300 --rp-km 2605.5 --lat-deg 3 \
  --plot $out/trajectory_tli_nominal.svg > /dev/null
$bin free-return symmetric --type 0Ai --plot $out/trajectory_free_return_0Ai.svg > /dev/null
$bin free-return symmetric --type 2Bi --plot $out/trajectory_free_return_2Bi.svg > /dev/null
$bin free-return general --plot $out/trajectory_free_return_general.svg > /dev/null
echo "wrote $out/trajectory_tli_nominal.svg $out/trajectory_free_return_{0Ai,2Bi,general}.svg"
