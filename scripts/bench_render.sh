#!/usr/bin/env bash
# The render benchmark of issue 10: the 100k-vertex Stanford dragon at
# 1280x720 with 4 samples, AO and shadow off, then both on at default
# quality, under the bundled probe's maps, then the same with a sun
# (issue 25: a sun.json of half a degree at elevation 45 degrees beside
# the maps, 16 sun rays a pixel; the same probe as --env in both, so the
# difference is the sun's rays). Prints each run's wall time, CPU time
# (user + sys) and render's --json summary (triangles, pixels, rays,
# seconds per stage).
# Usage: scripts/bench_render.sh   (needs ../shared/data/meshes)
set -euo pipefail
cd "$(dirname "$0")/.."
dragon=../shared/data/meshes/dragon_vrip_res2_bin.ply
if [ ! -f "$dragon" ]; then
    echo "skipped: $dragon absent (../shared/data)"
    exit 0
fi
cargo build --release --quiet --bin prefilter --bin render
bin=${CARGO_TARGET_DIR:-target}/release
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$bin/prefilter" samples/venice_sunset_1k.hdr -o "$work/maps" -q
# The same maps with a sun beside them (a residual would be the probe
# without its sun; here the probe itself stands in, named with --env).
cp -r "$work/maps" "$work/maps_sun"
cat > "$work/maps_sun/sun.json" <<'SUN'
{"direction": [0.5, 0.7071067811865476, 0.5], "angular_radius_deg": 0.5,
 "solid_angle_sr": 2.3924e-4, "irradiance": [40.0, 36.0, 30.0],
 "radiance": [167196.0, 150476.0, 125397.0], "illuminance": 36.4, "texels": 4,
 "threshold": 0.5}
SUN
run() {
    local label=$1 maps=$2
    shift 2
    echo "== render dragon 1280x720 --samples 4 $label"
    start=$(date +%s%N)
    /usr/bin/time -f "cpu s: %U user + %S sys" -o "$work/time.txt" \
        "$bin/render" --mesh "$dragon" --maps "$maps" --background samples/coffee.png \
        -o "$work/dragon.png" --width 1280 --height 720 --samples 4 --fit \
        --eye 0,1.2,3 --target 0,0,0 --quiet --json "$@" > "$work/summary.json"
    end=$(date +%s%N)
    echo "wall ms: $(( (end - start) / 1000000 ))"
    cat "$work/time.txt"
    cat "$work/summary.json"
}
run "(AO and shadow off)" "$work/maps" --ao off --shadow off
run "(AO and shadow on, defaults)" "$work/maps"
run "(AO and shadow on, defaults, with a sun)" "$work/maps_sun" --env samples/venice_sunset_1k.hdr
