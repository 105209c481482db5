#!/usr/bin/env bash
# Instructions per gyro sample of the whole SINS and MEKF steps, counted by callgrind (repeatable on a
# loaded machine, unlike wall time): the difference between runs of 16 000 and 8 000 samples / 8 000.
# Usage: benches/instructions.sh [path to a step_cost_probe binary]
set -euo pipefail
cd "$(dirname "$0")/.."
probe=${1:-target/release/examples/step_cost_probe}
[ "$#" -ge 1 ] || cargo build -q --release -p astrosins-core --example step_cost_probe
for what in sins mekf; do
    a=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$probe" "$what" 8000 2>&1 | awk '/refs:/ {gsub(",", "", $4); print $4}')
    b=$(valgrind --tool=callgrind --callgrind-out-file=/dev/null "$probe" "$what" 16000 2>&1 | awk '/refs:/ {gsub(",", "", $4); print $4}')
    echo "$what: $(( (b - a) / 8000 )) instructions per gyro sample"
done
