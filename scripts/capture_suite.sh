#!/usr/bin/env bash
# capture-merge measurement suite (issue 20): simulated captures of every
# probe in samples/ and ../shared/data/probes/*/ (less pmndrs_512), merged
# and scored against the truth (orientation errors, how far refinement moved
# the frames, the map error). A Markdown table on stdout, row by row; the
# summary and all rows in OUT/suite.md and OUT/suite.json.
# Usage: scripts/capture_suite.sh [--probes SUBSTR,...] [--seeds S,...]
#        [--cases NAME,...] [--frame-size WxH] [--width W] [--out DIR]
#        [--keep] [--merge-args "..."] [--bin-dir DIR]   (see --help)
# Exit status: 0 every row passed, 1 some row failed, 2 usage error.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo build --release --quiet --bins --example capture_suite
exec target/release/examples/capture_suite "$@"
