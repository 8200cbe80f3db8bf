#!/usr/bin/env bash
# The render benchmark of issue 10: the 100k-vertex Stanford dragon at
# 1280x720 with 4 samples, AO and shadow off, then both on at default
# quality, under the bundled probe's maps. Prints each run's wall time and
# render's --json summary (triangles, pixels, seconds per stage).
# Usage: scripts/bench_render.sh   (needs ../shared/data/meshes)
set -euo pipefail
cd "$(dirname "$0")/.."
dragon=../shared/data/meshes/dragon_vrip_res2_bin.ply
if [ ! -f "$dragon" ]; then
    echo "skipped: $dragon absent (../shared/data)"
    exit 0
fi
cargo build --release --quiet --bin prefilter --bin render
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
target/release/prefilter samples/venice_sunset_1k.hdr -o "$work/maps" -q
for extra in "--ao off --shadow off" ""; do
    echo "== render dragon 1280x720 --samples 4 ${extra:-(AO and shadow on, defaults)}"
    start=$(date +%s%N)
    # shellcheck disable=SC2086
    target/release/render --mesh "$dragon" --maps "$work/maps" --background samples/coffee.png \
        -o "$work/dragon.png" --width 1280 --height 720 --samples 4 --fit \
        --eye 0,1.2,3 --target 0,0,0 --quiet --json $extra > "$work/summary.json"
    end=$(date +%s%N)
    echo "wall ms: $(( (end - start) / 1000000 ))"
    cat "$work/summary.json"
done
