#!/usr/bin/env bash
# Regenerates the pictures of docs/gallery.md from the worked examples (issue 18).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin lunar-target
bin=target/release/lunar-target
out=docs/figures
nominal=(--epoch "2000-01-11T12:00:00 TDB" --altitude-km 300 --rp-km 2605.5 --lat-deg 3)
$bin tli "${nominal[@]}" --plot $out/trajectory_tli_nominal.svg > /dev/null
$bin tli "${nominal[@]}" --guess 3.1158,136.9 --plot $out/trajectory_tli_second.svg > /dev/null
# One day after the nominal burn, with a 1 m/s error in the x velocity.
$bin midcourse --epoch "2000-01-12T12:00:00 TDB" --position=182632.288419,79209.180041,14618.844955 \
  --velocity=1.077974863,0.835102360,0.223789564 --rp-km 2605.5 --lat-deg 3 \
  --plot $out/trajectory_midcourse.svg > /dev/null
$bin free-return symmetric --type 0Ai --plot $out/trajectory_free_return_0Ai.svg > /dev/null
$bin free-return symmetric --type 2Bi --plot $out/trajectory_free_return_2Bi.svg > /dev/null
$bin free-return general --plot $out/trajectory_free_return_general.svg > /dev/null
$bin free-return general --model de421 --plot $out/trajectory_free_return_de421.svg > /dev/null
$bin propagate --epoch "2000-01-11T12:00:00 TDB" --position=-5146.304636,-4107.773048,-1113.217688 \
  --velocity=6.851238513,-7.655325577,-3.424505815 --stop duration --duration-s 864000 \
  --plot $out/trajectory_propagate_coast.svg > /dev/null
tmp=$(mktemp -d)
$bin loi optimize --plot "$tmp/loi" > /dev/null
mv "$tmp/loi-panels.svg" $out/trajectory_loi_fixed.svg
rm -rf "$tmp"
echo "wrote $out/trajectory_*.svg"
