#!/usr/bin/env bash
# cmft's README job side by side with `prefilter --method accurate`: CPU
# seconds of each, their ratio, and each level's error of one against the
# other.
#
#   scripts/bench_cmft.sh CMFT_BINARY [BIN_DIR]
#
# cmft is on no package registry: build it from its public source
# (github.com/dariomanesku/cmft, HEAD cad5f31 was used: its src/**.cpp
# compiled with g++ -O3 -std=c++11, runtime/ left out) outside this
# repository and pass the binary. Without one the script says so and exits
# 0. BIN_DIR holds prefilter (default target/release, built first).
#
# The job (cmft's README "Performance", test case #1): a 256 cube in, 8
# levels, gloss scale 8, bias 1, phongbrdf (exponent 2^(8 g + 1) + 1), no
# edge fixup, the same thread count (2) for both. The input is cmft's own
# 256 cube of samples/venice_sunset_1k.hdr (`--filter none`, a float DDS),
# which both tools read: our DDS reader applies the cube rule of
# docs/CONVENTIONS.md section 3, under which cmft's files read as its own
# directions (tests/data/venice_cmft_*), so the two outputs are compared
# texel for texel, face by face. CPU seconds are user + system
# (/usr/bin/time), the median of RUNS (default 3) runs, the tools
# alternated.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
if [[ $# -lt 1 || ! -x "${1:-}" ]]; then
    echo "bench_cmft.sh: skipped: no cmft binary given (usage: scripts/bench_cmft.sh CMFT_BINARY [BIN_DIR]; build cmft from github.com/dariomanesku/cmft)"
    exit 0
fi
cmft=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
if [[ $# -ge 2 ]]; then
    bin=$(cd "$2" && pwd)
else
    cargo build --release --quiet --bin prefilter
    bin=${CARGO_TARGET_DIR:-$repo/target}/release
fi
runs=${RUNS:-3}
threads=2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

"$cmft" --input "$repo/samples/venice_sunset_1k.hdr" --filter none --srcFaceSize 256 \
    --dstFaceSize 256 --outputNum 1 --output0 cube256 --output0params dds,rgba32f,cubemap \
    >/dev/null
# Our ladder, typed: cmft's s_m = 2^(8 (1 - m / (M - 1.0000001)) + 1) + 1
# (phongbrdf), in f32 as cmft forms it, largest first.
shininess=$(python3 -c '
import numpy as np
M = 8
s = [np.float32(2.0) ** (np.float32(8) * max(np.float32(0), np.float32(1) - np.float32(m) / (np.float32(M) - np.float32(1.0000001))) + np.float32(1)) + np.float32(1) for m in range(M)]
print(",".join(repr(float(v)) for v in s))')

cmft_job=("$cmft" --input cube256.dds --filter radiance --srcFaceSize 256 --dstFaceSize 256
    --excludeBase false --mipCount 8 --glossScale 8 --glossBias 1
    --lightingModel phongbrdf --edgeFixup none --numCpuProcessingThreads $threads
    --useOpenCL false --outputNum 1 --output0 cmft_out
    --output0params dds,rgba32f,cubemap)
our_job=("$bin/prefilter" cube256.dds -o ours --method accurate --mip-chain --format dds
    --size 256 --mip-count 8 --shininess "$shininess" --no-irradiance
    --threads $threads --quiet)
# User + system CPU seconds of one run.
cpu() {
    /usr/bin/time -f "%U %S" -o cpu.txt "$@" >/dev/null
    awk '{print $1 + $2}' cpu.txt
}

cmft_times=()
our_times=()
for _ in $(seq "$runs"); do
    cmft_times+=("$(cpu "${cmft_job[@]}")")
    rm -rf ours
    our_times+=("$(cpu "${our_job[@]}")")
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
mc=$(median "${cmft_times[@]}")
mo=$(median "${our_times[@]}")
echo "shininess (phongbrdf s + 1): $shininess"
echo "cmft CPU seconds: ${cmft_times[*]} (median $mc)"
echo "prefilter --method accurate CPU seconds: ${our_times[*]} (median $mo)"
echo "ratio cmft / accurate: $(awk -v a="$mc" -v b="$mo" 'BEGIN {printf "%.1f", a / b}')x"

# Per level: relative RMSE of cmft's output against ours (the reference),
# solid-angle weighted over the six faces, and where it is largest.
python3 - cmft_out.dds ours/reflection_chain.dds <<'EOF'
import sys, numpy as np
def read(p):
    b = open(p, 'rb').read()
    h = np.frombuffer(b[4:128], dtype='<u4')
    width, mips = int(h[3]), max(1, int(h[6]))
    off = 128 + (20 if b[84:88] == b'DX10' else 0)
    data = np.frombuffer(b[off:], dtype=np.float32)
    faces, pos = [], 0
    for f in range(6):
        levels = []
        for m in range(mips):
            s = max(1, width >> m)
            levels.append(data[pos:pos + s * s * 4].reshape(s, s, 4)[..., :3].astype(np.float64))
            pos += s * s * 4
        faces.append(levels)
    return faces
def solid_angles(s):
    e = 2 * np.arange(s + 1) / s - 1
    x, y = np.meshgrid(e, e)
    a = np.arctan2(x * y, np.sqrt(x * x + y * y + 1))
    return a[:-1, :-1] - a[1:, :-1] - a[:-1, 1:] + a[1:, 1:]
cm, us = read(sys.argv[1]), read(sys.argv[2])
print("level | side | rel RMSE cmft vs accurate | max rel | where the max is")
for m in range(min(len(cm[0]), len(us[0]))):
    s = cm[0][m].shape[0]
    w = np.abs(solid_angles(s))[None, :, :, None]
    c = np.stack([cm[f][m] for f in range(6)])
    u = np.stack([us[f][m] for f in range(6)])
    rmse = np.sqrt((w * (c - u) ** 2).sum() / (w * u ** 2).sum())
    rel = np.abs(c - u).max(axis=-1) / np.maximum(np.abs(u).max(axis=-1), 1e-30)
    f, j, i = np.unravel_index(rel.argmax(), rel.shape)
    edge = min(i, j, s - 1 - i, s - 1 - j)
    print(f"{m} | {s} | {100 * rmse:.3f} % | {100 * rel.max():.2f} % | face {f}, texel ({i}, {j}), {edge} texels from an edge")
EOF
cat <<'NOTE'
Where cmft differs, and the likely reasons (docs/performance.md, "Beside
cmft"): it looks at a box of half-width angle / 2 in face coordinates
around each output texel (a linear angle-to-texel map), spilled onto the
neighbouring faces, which is not conservative where the cone's footprint
is larger than the box: near face edges and corners, and for the wide
lobes of the last levels, so part of the lobe inside the 1e-5 cut-off can
be missing there (the largest differences above sit next to face edges).
It also sums in float with tabulated solid angles and a scalar powf per
texel; accurate sums every texel of the cone with its exact solid angle,
f32 lanes folded into f64. Both normalise by the weight sum and cut at 1e-5.
NOTE
