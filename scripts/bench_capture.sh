#!/bin/sh
# capture-merge benchmark (issues 11 and 20): 48 frames of 640x480 (16
# orientations x a 3-frame bracket) into a 2048x1024 map, all cores.
# Prints one table row per configuration: wall seconds and CPU seconds
# (user + system, from /usr/bin/time when it is there) of capture-merge
# alone: the capture-simulate run that makes the frames is not timed. On
# this shared machine compare CPU seconds, and alternate the runs you
# compare. The binaries are the release build in CARGO_TARGET_DIR (as
# cargo puts them), or target/ without it.
# Usage: scripts/bench_capture.sh [WORK_DIR]
set -eu
dir=${1:-$(mktemp -d)}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin capture-simulate --bin capture-merge
bin=${CARGO_TARGET_DIR:-target}/release
$bin/capture-simulate samples/venice_sunset_1k.hdr -o "$dir/capture" --orientations 16 \
    --exposure bracket:4,0.125,0.00390625 --noise 0.003 --imu-noise-deg 0.5 \
    --imu-drift-deg 3 --quiet
echo "| frames | map | refine | threads | seconds (wall) | CPU seconds (user + system) |"
echo "|---|---|---|---|---|---|"
for refine in features none; do
    if [ -x /usr/bin/time ]; then
        /usr/bin/time -f "%e %U %S" -o "$dir/time_$refine" \
            $bin/capture-merge "$dir/capture" -o "$dir/out_$refine.exr" --refine $refine --quiet
        read -r wall user sys < "$dir/time_$refine"
        cpu=$(echo "$user + $sys" | bc)
    else
        start=$(date +%s.%N)
        $bin/capture-merge "$dir/capture" -o "$dir/out_$refine.exr" --refine $refine --quiet
        end=$(date +%s.%N)
        wall=$(echo "$end - $start" | bc)
        cpu="n/a"
    fi
    printf "| 48 x 640x480 | 2048x1024 | %s | %s | %.1f | %s |\n" $refine "$(nproc)" "$wall" "$cpu"
done
