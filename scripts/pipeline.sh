#!/bin/sh
# The whole pipeline on the bundled probe: simulate a phone capture, merge
# it, prefilter the merged map and the original probe, and compare the two.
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

if [ -x $bin/render ]; then
    echo "render: see the render README section; not wired into this script yet"
else
    echo "render: not in this checkout yet (issue: render); skipped"
fi
