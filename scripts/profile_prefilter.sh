#!/usr/bin/env bash
# Where the quick start's prefilter spends its time (issue 28): samples the
# whole process with `perf record` (call stacks by DWARF unwinding) and
# sorts every sample into one stage by the frames on its stack:
#
#   read     decoding the input (io::read_map_and_layout, the HDR/EXR/PNG readers)
#   hygiene  the radiance checks and --sanitize (envmap::hygiene)
#   pyramid  the box pyramid of reduced/mipmap/auto (envmap::pyramid)
#   prep     accurate's per-input tables, built once per input and level:
#            directions, solid angles, row bounds (accurate::source::Source::of)
#   filter   everything else under prefilter:: (the kernels, tiling, bounds)
#   sun      --sun auto: finding the sun, the fill, and writing residual.exr
#            and the light files (sun::, pipeline::prefilter::sun)
#   write    encoding and writing outputs and the manifest (io::write_map,
#            io::atomic, the EXR/KTX2/DDS encoders, miniz/zstd)
#   other    start-up, thread pool, page faults, and samples whose stack
#            could not be unwound to a lightprobe frame
#
# A sample counts for the first stage in that order (read before filter, so
# a reader's own helpers are not counted as filtering), which makes the
# stages add up to 100 %. Percentages are of CPU samples, so they are CPU
# time on all threads; at 4000 Hz a one-second job gives ~4000 samples and a
# stage's share is good to about half a percent.
#
# Usage: scripts/profile_prefilter.sh [--input PROBE] [BIN_DIR] [-- PREFILTER ARGS...]
#   default job: the quick start's `prefilter samples/venice_sunset_1k.hdr -o OUT`
#   e.g. scripts/profile_prefilter.sh target/release -- --method auto
#   --input: another probe (a float32 residual: --input
#   ../shared/data/probes/polyhaven_1k/rooitou_park_1k.hdr -- --sun auto)
# Needs perf and python3; prints a reason and exits 0 without them.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
bin=""
probe=samples/venice_sunset_1k.hdr
if [[ ${1:-} == "--input" ]]; then
    if [[ $# -lt 2 || ! -f $2 ]]; then
        echo "usage: --input needs a probe file (got '${2:-}')" >&2
        exit 2
    fi
    probe=$2
    shift 2
fi
if [[ $# -ge 1 && $1 != "--" ]]; then
    bin=$(cd "$1" && pwd)
    shift
fi
[[ ${1:-} == "--" ]] && shift
extra=("$@")
for tool in perf python3; do
    if ! command -v "$tool" > /dev/null; then
        echo "skipped: $tool not found"
        exit 0
    fi
done
if [[ -z $bin ]]; then
    cargo build --release --quiet --bin prefilter
    bin=$repo/${CARGO_TARGET_DIR:-target}/release
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
if ! perf record -q -F 4000 --call-graph dwarf,32768 -o "$work/perf.data" \
    "$bin/prefilter" "$probe" -o "$work/out" --quiet "${extra[@]}" \
    2> "$work/perf.err"; then
    echo "skipped: perf record failed ($(head -1 "$work/perf.err"))"
    exit 0
fi
perf script -i "$work/perf.data" -F ip,sym 2> /dev/null > "$work/stacks.txt"
python3 - "$work/stacks.txt" "prefilter $probe -o OUT ${extra[*]}" <<'PY'
import re, sys
stages = [
    ("read", r"lightprobe::io::read_map|lightprobe::io::hdr::|lightprobe::io::openexr::decode|lightprobe::io::ldr|lightprobe::io::ktx2::read|lightprobe::io::dds::read"),
    ("hygiene", r"lightprobe::envmap::hygiene"),
    ("pyramid", r"lightprobe::envmap::pyramid"),
    ("sun", r"lightprobe::sun::|lightprobe::pipeline::prefilter::sun::"),
    ("write", r"lightprobe::io::write|lightprobe::io::atomic|lightprobe::io::openexr::encode|lightprobe::io::ktx2|lightprobe::io::dds|lightprobe::io::manifest|miniz_oxide|zstd|exr::"),
    ("prep", r"lightprobe::prefilter::accurate::source::(Source::of|\{impl#\d+\}::of)"),
    ("filter", r"lightprobe::prefilter::"),
]
rx = [(name, re.compile(p)) for name, p in stages]
counts = {name: 0 for name, _ in stages}
counts["other"] = 0
total = 0
frames = []

def flush():
    global total
    if not frames:
        return
    total += 1
    for name, r in rx:
        if any(r.search(f) for f in frames):
            counts[name] += 1
            return
    counts["other"] += 1

for line in open(sys.argv[1], errors="replace"):
    if line.strip() == "":
        flush()
        frames = []
    else:
        frames.append(line.strip())
flush()
print(f"`{sys.argv[2].strip()}`: {total} samples (~{total / 4000:.2f} CPU s)\n")
print("| stage | share of CPU samples |")
print("|---|---:|")
for name in [n for n, _ in stages] + ["other"]:
    print(f"| {name} | {100 * counts[name] / max(total, 1):.1f} % |")
PY
