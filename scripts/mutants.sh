#!/usr/bin/env bash
# Mutation testing of the named source files: does the suite notice when
# their code is broken on purpose? cargo-mutants (`cargo install
# cargo-mutants`) changes one operator, constant or function body at a
# time, rebuilds and runs the tests; a mutant the tests let through
# ("missed") is code that no test checks.
#
#   scripts/mutants.sh src/envmap/metric.rs [FILE...]
#
# Environment:
#   MUTANTS_FILTER  test-name filters passed to the test binaries (e.g.
#                   "metrics compare"): a run over a file whose tests are
#                   known is many times cheaper than the whole suite. A
#                   mutant that only an unfiltered test would catch shows as
#                   missed, so check survivors without the filter.
#   MUTANTS_JOBS    parallel builds (default 1: each build takes both cores).
#   MUTANTS_OUT     where the report goes (default target/mutants).
#
# The build uses the `mutants` profile of Cargo.toml: the release profile's
# optimisation (the f64 twins and full-size probes are unusable in debug)
# with incremental builds and no debug info, which makes each mutant's
# rebuild cheaper (measured on this 2-core machine: a mutant of
# src/envmap/metric.rs rebuilds in 3 to 15 s, against 84 s with the
# release profile, whose builds are not incremental). Each run first
# builds and tests the unmutated tree (its baseline) in a copy that starts
# from target/ (--copy-target): 4.5 to 9 minutes here, less once
# `cargo test --profile mutants --lib --test tests --no-run` has been run.
# The tests are the library's unit tests and the one integration-test
# binary (`--lib --test tests`; doctests and the binaries' own unit tests
# are left out). Survivors are printed at the end, one a line, as
# `file:line:col: replace ... with ...`.
set -euo pipefail

if [ $# -eq 0 ]; then
    echo "usage: scripts/mutants.sh FILE..." >&2
    exit 2
fi
cd "$(dirname "$0")/.."
command -v cargo-mutants >/dev/null || {
    echo "error: cargo-mutants is not installed: cargo install cargo-mutants" >&2
    exit 1
}

out="${MUTANTS_OUT:-target/mutants}"
args=()
for file in "$@"; do
    [ -f "$file" ] || { echo "error: $file: no such file" >&2; exit 2; }
    args+=(--file "$file")
done

test_args=(--lib --test tests)
if [ -n "${MUTANTS_FILTER:-}" ]; then
    # shellcheck disable=SC2206 # one filter per word, on purpose
    test_args+=(-- ${MUTANTS_FILTER})
fi

status=0
cargo mutants "${args[@]}" \
    --profile mutants \
    --copy-target=true \
    --jobs "${MUTANTS_JOBS:-1}" \
    --output "$out" \
    --no-shuffle \
    -- "${test_args[@]}" || status=$?

# cargo-mutants exits 0 when every mutant was caught, 2 when some were
# missed, 3 on timeouts; anything else means the run itself failed.
case "$status" in
    0 | 2 | 3) ;;
    *)
        echo "error: cargo-mutants failed (exit $status); no survivors to report" >&2
        exit "$status"
        ;;
esac
missed="$out/mutants.out/missed.txt"
echo
if [ -s "$missed" ]; then
    echo "survivors ($(wc -l <"$missed")):"
    cat "$missed"
else
    echo "survivors: none"
fi
for kind in caught missed timeout unviable; do
    f="$out/mutants.out/$kind.txt"
    printf '%s: %s\n' "$kind" "$( [ -f "$f" ] && wc -l <"$f" || echo 0)"
done
exit "$status"
