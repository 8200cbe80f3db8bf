#!/usr/bin/env bash
# Hashes of what every tool writes on a fixed set of jobs, to check that a
# change of shape is not a change of behaviour, or that two machines (or two
# LIGHTPROBE_SIMD levels) write the same bytes.
#
#   scripts/output_hashes.sh [BIN_DIR] > hashes.txt
#   diff before.txt after.txt
#
# BIN_DIR holds the five tools (default target/release, built first if the
# default is used). Every output file is listed with its SHA-256. JSON files
# (manifests, reports, --json output) are hashed after the values of their
# metadata keys (`seconds`, timings, thread counts, the SIMD level that ran)
# are replaced by null, with their key order kept, so that a key that moves
# or changes its spelling still shows.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
if [[ $# -ge 1 ]]; then
    bin=$(cd "$1" && pwd)
else
    cargo build --release --quiet --bins
    bin=$repo/target/release
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
# Inputs by relative paths, so that manifests (which record the input as
# given) hash the same from any checkout.
ln -s "$repo/samples" samples
ln -s "$repo/tests/data" data
probe=samples/venice_sunset_1k.hdr
pf() { "$bin/prefilter" --threads 2 --quiet "$@" >/dev/null; }

# prefilter: the quick start, every method, format, layout, lobe and export.
pf "$probe" -o quick
pf "$probe" -o mipmap --method mipmap --size 32
pf "$probe" -o sh --method sh --size 32 --sh-export three
pf "$probe" -o sh_hann --method sh --sh-bands 9 --sh-window hann --size 16
pf "$probe" -o reduced --method reduced --size 32
pf "$probe" -o auto --method auto --size 32 --shininess 2.5,40,1000
pf "$probe" -o hdr_cross --format hdr --layout cross --size 16 --preview
pf "$probe" -o vcross --layout vcross --size 16 --no-irradiance --shininess 80
pf "$probe" -o strips --layout hstrip --size 16 --half --no-irradiance --shininess 10
pf "$probe" -o faces --layout faces --size 16 --no-irradiance --shininess 10
pf "$probe" -o ktx2_chain --format ktx2 --mip-chain --size 32 --mip-count 4
pf "$probe" -o dds_half --format dds --half --size 16 --shininess 10
pf "$probe" -o ktx2_e5 --format ktx2 --rgb9e5 --size 16 --shininess 10
pf "$probe" -o ggx --lobe ggx --roughness 0.1,0.5,1 --size 16 --brdf-lut lut.exr --brdf-lut-size 32
pf "$probe" -o ggx_chain --lobe ggx --format dds --mip-chain --size 32 --mip-count 4 \
    --roughness-ladder filament --method auto
pf data/venice_cmft_cube64.dds -o from_dds --size 16 --shininess 10

# compare: two folders, one map pair, a small study.
"$bin/compare" quick mipmap --json >compare_folders.json || true
"$bin/compare" quick/reflection_s80.exr sh/reflection_s80.exr --json >compare_maps.json
"$bin/compare" study "$probe" -o study --size 8 --repeat 1 --threads 2 --quiet \
    --shininess 10,80 --methods mipmap,sh,accurate

# render: the bunny under the quick start's maps, with its shadow.
"$bin/render" --mesh samples/bunny.obj --maps quick --background samples/coffee.png \
    -o render.png --exr render.exr --width 160 --height 120 --threads 2 --quiet --json >render.json

# capture: simulate, merge with and without refinement, calibrate.
"$bin/capture-simulate" "$probe" -o cap --frame-size 160x120 --exposure bracket:4,0.25 \
    --noise 0.003 --imu-noise-deg 0.5 --imu-drift-deg 2 --seed 7 >/dev/null
"$bin/capture-merge" cap -o merged.exr --width 256 --coverage coverage.png --report merge.json \
    --threads 2 --quiet
"$bin/capture-merge" cap -o merged_none.exr --width 256 --refine none --threads 2 --quiet
"$bin/capture-merge" calibrate data/memorial_crop30_step4 -o response.json >/dev/null

find . -type f | LC_ALL=C sort | while read -r f; do
    f=${f#./}
    case $f in
    *.json)
        python3 - "$f" <<'EOF'
import hashlib, json, re, sys
volatile = re.compile(r"(^|_)(seconds|secs|elapsed|wall|cpu|threads|simd|timing|timings|speedup|load)($|_)")
def scrub(v):
    if isinstance(v, dict):
        return {k: (None if volatile.search(k) else scrub(x)) for k, x in v.items()}
    if isinstance(v, list):
        return [scrub(x) for x in v]
    return v
data = json.load(open(sys.argv[1]), object_pairs_hook=dict)
text = json.dumps(scrub(data), indent=1, sort_keys=False)
print(hashlib.sha256(text.encode()).hexdigest() + "  " + sys.argv[1] + " (metadata scrubbed)")
EOF
        ;;
    *.md | *.csv)
        # Study tables carry timings: hash them with digits in time-like
        # columns kept out is not possible generically, so list their size.
        echo "$(wc -l <"$f") lines  $f (timings inside: not hashed)"
        ;;
    *) sha256sum "$f" ;;
    esac
done
