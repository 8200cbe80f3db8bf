#!/usr/bin/env bash
# The full bad-input campaign of issue 21: thousands of fixed-seed mutants
# per format of the bundled meshes (OBJ, ASCII and binary PLY, glTF, GLB,
# through `render`) and of a tiny capture set (capture.json, imu.csv, the
# frames' PNGs, the response, through `capture-merge`), each run under an
# address-space limit and a timeout and held to the rules of a bad input:
# exit 0, 1 or 2; when not 0, one line on stderr starting `error: `; no
# `panicked`; no timeout; peak RSS under the bound. It is the test
# `hostile::campaign` (tests/hostile/campaign/, where the mutator, the
# bounds and the formats are), which `cargo test` runs with a few hundred
# mutants per format; mutant k of a format is the same at any count.
#
#   scripts/fuzz_inputs.sh [MUTANTS_PER_FORMAT]     (default 3000)
#
# Prints each format's summary (mutants, exit statuses, the slowest run,
# the largest peak RSS), then the slowest mutants of all, from the
# per-mutant logs it keeps in target/campaign/ (FORMAT.tsv: number, exit,
# seconds, recipe, stderr). A failing mutant's files are kept in
# tests/output/hostile_campaign/, and the test's failure message gives its
# recipe, command and output; the exit status is the test's.
# On this 2-core machine 3000 per format take about 2 minutes after the
# build.
set -euo pipefail

cd "$(dirname "$0")/.."
mutants="${1:-3000}"
case "$mutants" in
    '' | *[!0-9]*)
        echo "usage: scripts/fuzz_inputs.sh [MUTANTS_PER_FORMAT]" >&2
        exit 2
        ;;
esac
log=target/campaign
rm -rf "$log"
mkdir -p "$log"
started=$SECONDS
status=0
LIGHTPROBE_MUTANTS="$mutants" LIGHTPROBE_CAMPAIGN_LOG="$log" \
    cargo test --release --test tests hostile::campaign -- --nocapture \
    2>&1 | tee "$log/test.out" || status=$?

echo
echo "== campaign: $mutants mutants per format, $((SECONDS - started)) s (build included)"
grep '^campaign ' "$log/test.out" || echo "no summary: the test did not run (see $log/test.out)"
if compgen -G "$log/*.tsv" >/dev/null; then
    echo "== exit statuses of all formats"
    cut -f2 "$log"/*.tsv | sort | uniq -c | sort -rn
    echo "== the 5 slowest mutants"
    for f in "$log"/*.tsv; do
        sed "s|^|$(basename "$f" .tsv) |" "$f"
    done | sort -t$'\t' -k3 -rn | head -5 | cut -f1-4
fi
grep -E '^\s+broke: ' "$log/test.out" | sort | uniq -c || true
exit "$status"
