#!/bin/sh
# capture-merge benchmark (issue 11): 48 frames of 640x480 (16 orientations
# x a 3-frame bracket) into a 2048x1024 map, refinement on, all cores.
# Prints one table row per configuration.
set -eu
dir=${1:-$(mktemp -d)}
cargo build --release --quiet --bins
bin=target/release
$bin/capture-simulate samples/venice_sunset_1k.hdr -o "$dir/capture" --orientations 16 \
    --exposure bracket:4,0.125,0.00390625 --noise 0.003 --imu-noise-deg 0.5 \
    --imu-drift-deg 3 --quiet
echo "| frames | map | refine | threads | seconds (wall) |"
echo "|---|---|---|---|---|"
for refine in features none; do
    start=$(date +%s.%N)
    $bin/capture-merge "$dir/capture" -o "$dir/out_$refine.exr" --refine $refine --quiet
    end=$(date +%s.%N)
    printf "| 48 x 640x480 | 2048x1024 | %s | %s | %.1f |\n" $refine "$(nproc)" "$(echo "$end - $start" | bc)"
done
