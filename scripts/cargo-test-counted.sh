#!/usr/bin/env bash
# Runs `cargo test "$@"` and fails unless it passed, at least $MIN_TESTS tests ran (a run which
# collects no test cannot pass silently) and no test was ignored (`#[ignore]`) unless it is listed
# as `rust:<test name> | reason` in tests/allowed_skips.txt (the Python suite's allowlist).
set -euo pipefail
min=${MIN_TESTS:-1}
allow=${PYTEST_COUNTED_ALLOWLIST:-$(dirname "$0")/../tests/allowed_skips.txt}
log=$(mktemp)
trap 'rm -f "$log"' EXIT
cargo test "$@" 2>&1 | tee "$log"
sum() { grep -E '^test result: ' "$log" | sed -E "s/.* ([0-9]+) $1.*/\1/" | awk '{s+=$1} END {print s+0}'; }
passed=$(sum passed)
ignored=$(sum ignored)
echo "cargo test: $passed tests passed in all (at least $min required), $ignored ignored"
bad=0
if [ "$ignored" -gt 0 ]; then
    while read -r name; do
        if ! grep -qE "^rust:${name//./\\.}[[:space:]]*\|[[:space:]]*[^[:space:]]" "$allow" 2>/dev/null; then
            echo "ignored and not in $allow: $name" >&2
            bad=1
        fi
    done < <(sed -nE 's/^test (.+) \.\.\. ignored.*/\1/p' "$log")
    # An ignored count without names (a summary only) cannot be checked against the list.
    if [ "$bad" -eq 0 ] && ! grep -qE '^test .+ \.\.\. ignored' "$log"; then
        echo "cargo test reports $ignored ignored tests without their names" >&2
        bad=1
    fi
fi
if [ "$passed" -lt "$min" ]; then
    echo "cargo test ran $passed tests, fewer than the $min required" >&2
    exit 1
fi
exit "$bad"
