#!/bin/sh
# The whole pipeline on the bundled probe: simulate a phone capture, merge
# it, prefilter the merged map and the original probe, compare the two, and
# render the bunny onto the table under the captured light.
# Usage: scripts/pipeline.sh [OUTDIR]   (default: pipeline_out)
set -eu
out=${1:-pipeline_out}
probe=samples/venice_sunset_1k.hdr
cargo build --release --quiet --bins
bin=target/release
mkdir -p "$out"

$bin/capture-simulate "$probe" -o "$out/capture" \
    --exposure bracket:4,0.125,0.00390625 --noise 0.003 \
    --imu-noise-deg 0.5 --imu-drift-deg 3 --quiet
echo "capture:      $out/capture (capture.json, frames/, imu.csv, truth.json)"

$bin/capture-merge "$out/capture" -o "$out/merged.exr" --width 1024 \
    --coverage "$out/coverage.png" --report "$out/report.json" --quiet
echo "merged map:   $out/merged.exr (coverage $out/coverage.png, report $out/report.json)"

$bin/prefilter "$out/merged.exr" -o "$out/prefiltered_capture" --preview --quiet
$bin/prefilter "$probe" -o "$out/prefiltered_probe" --preview --quiet
echo "prefiltered:  $out/prefiltered_capture (from the capture), $out/prefiltered_probe (from the probe)"

echo "compare (reference: the probe's maps; candidate: the capture's):"
$bin/compare "$out/prefiltered_probe" "$out/prefiltered_capture"

$bin/render --mesh samples/bunny.obj --maps "$out/prefiltered_capture" --env "$out/merged.exr" \
    --background samples/coffee.png -o "$out/bunny_captured_light.png" \
    --scale 0.07 --rotate-deg 0,30,0 --translate -1,0,0.7 \
    --eye 0,1.6,2.8 --target 0,0,0 --fov-deg 45 --exposure -1 --quiet
echo "render:       $out/bunny_captured_light.png (the bunny on the table under the captured light)"
