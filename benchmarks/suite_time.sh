#!/usr/bin/env bash
# The README's set-up and test command as CI runs them, timed: a fresh clone of REV (default
# HEAD) in a temporary folder, `CI=true bash .ci/run` there, and its wall time; with --load,
# under one busy loop per core for as long as it runs. Prints .ci/run's exit code, its wall
# time, the main job's line and pytest's durations and closing line; the whole output is kept
# in the clone's folder (printed last).
#
#   bash benchmarks/suite_time.sh            # quiet machine
#   bash benchmarks/suite_time.sh --load     # the same under a 2-core (nproc) background load
#   bash benchmarks/suite_time.sh --load REV
#
# For a fresh machine's figures, remove the Debian tools the tests install first
# (apt-get purge chromium chromium-common graphviz; apt-get autoremove): the tests install
# them again. Figures: benchmarks/RESULTS.md, "Test suite".
set -euo pipefail
load=0
if [ "${1:-}" = "--load" ]; then load=1; shift; fi
rev=${1:-HEAD}
top=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
folder=$(mktemp -d -t agriq_suite_time.XXXXXX)
git clone -q "$top" "$folder/repo"
git -C "$folder/repo" checkout -q "$(git -C "$top" rev-parse "$rev")"
loops=()
stop_loops() { [ ${#loops[@]} -eq 0 ] || kill "${loops[@]}" 2>/dev/null || true; }
trap stop_loops EXIT
if [ $load -eq 1 ]; then
    for _ in $(seq "$(nproc)"); do sh -c 'while :; do :; done' & loops+=($!); done
fi
start=$(date +%s.%N)
set +e
(cd "$folder/repo" && CI=true bash .ci/run) > "$folder/ci.log" 2>&1
code=$?
set -e
end=$(date +%s.%N)
stop_loops
loops=()
echo "commit $(git -C "$folder/repo" rev-parse --short HEAD), $(nproc) cores, load: $([ $load -eq 1 ] && echo "one busy loop per core" || echo none)"
echo ".ci/run exit $code in $(awk -v a="$start" -v b="$end" 'BEGIN {printf "%.0f", b - a}') s"
grep -E "^simulated .* of wall time" "$folder/ci.log" || true
sed -n '/slowest 20 durations/,$p' "$folder/ci.log"
echo "output: $folder/ci.log"
