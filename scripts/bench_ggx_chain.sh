#!/usr/bin/env bash
# The GGX mip chain beside the Phong chain (issues 13 and 28): 256 cube,
# 7 levels, from the bundled probe, by --method auto (and accurate with
# --accurate), through the release binary. Each job runs RUNS times (default
# 3), the chains alternated, and is measured in CPU seconds (user + system of
# the whole process, /usr/bin/time), the only figure that holds on a shared
# machine; prints every run, the medians and GGX's median over Phong's
# (issue 28's target: at most 1.5 by auto).
# Usage: scripts/bench_ggx_chain.sh [--accurate] [BIN]   (BIN default
#        target/release/prefilter, after cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/.."
methods=auto
if [[ ${1:-} == --accurate ]]; then
    methods="auto accurate"
    shift
fi
bin=${1:-target/release/prefilter}
runs=${RUNS:-3}
probe=samples/venice_sunset_1k.hdr
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}'; }
printf '| chain | method | CPU s per run | median |\n|---|---|---|---:|\n'
for method in $methods; do
    phong=() ggx=()
    for _ in $(seq "$runs"); do
        for lobe in phong ggx; do
            cpu=$( { /usr/bin/time -f '%U %S' "$bin" "$probe" -o "$out/$lobe" --mip-chain \
                --format ktx2 --size 256 --lobe "$lobe" --method "$method" --quiet; } 2>&1 |
                awk 'END {print $1 + $2}')
            if [[ $lobe == phong ]]; then phong+=("$cpu"); else ggx+=("$cpu"); fi
        done
    done
    mp=$(median "${phong[@]}") mg=$(median "${ggx[@]}")
    printf '| phong | %s | %s | %s |\n' "$method" "${phong[*]}" "$mp"
    printf '| ggx | %s | %s | %s |\n' "$method" "${ggx[*]}" "$mg"
    printf '| ggx / phong | %s | | %s |\n' "$method" "$(awk -v g="$mg" -v p="$mp" 'BEGIN {printf "%.2f", g / p}')"
done
