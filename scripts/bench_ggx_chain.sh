#!/usr/bin/env bash
# The GGX mip chain beside the Phong chain (issue 13): 256 cube, 7 levels,
# from the bundled probe, by --method accurate and auto, through the
# release binary. Prints wall-clock seconds of filtering (the manifest's
# per-level seconds summed), so ratios within one run compare like with like.
# Usage: scripts/bench_ggx_chain.sh   (after cargo build --release)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/prefilter
probe=samples/venice_sunset_1k.hdr
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '| chain | method | filtering s |\n|---|---|---:|\n'
for lobe in phong ggx; do
  for method in accurate auto; do
    "$bin" "$probe" -o "$out/$lobe-$method" --mip-chain --format ktx2 --size 256 \
      --lobe "$lobe" --method "$method" --quiet
    seconds=$(python3 -c "import json,sys; m=json.load(open(sys.argv[1])); print('%.2f' % sum(o['seconds'] for o in m['outputs'] if o['kind']=='reflection_chain'))" "$out/$lobe-$method/manifest.json")
    printf '| %s | %s | %s |\n' "$lobe" "$method" "$seconds"
  done
done
