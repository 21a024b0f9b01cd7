#!/usr/bin/env bash
# Regenerates docs/performance.md, docs/img/perf_study.svg and docs/print-ready.md with one
# release binary: the speed sweep (small and medium sizes with PyMeshLab), the largest case
# (~350 MB) and the model × pattern matrix run side by side, so that the whole measurement fits
# in about half an hour on 2 shared cores. CPU seconds are what to compare; wall times include
# the three streams competing with each other and with whatever else runs (the load average is
# recorded with every run).
#
#   bash scripts/measure_all.sh [WORK_DIR]      # default /tmp/solidtex_measure
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-/tmp/solidtex_measure}
mkdir -p "$work/bin" "$work/sweep" "$work/top" "$work/matrix"

until cargo build --release; do
    echo "build failed (someone may be mid-edit); retrying in 60 s" >&2
    sleep 60
done
cp -p target/release/solidtex "$work/bin/solidtex"

python3 scripts/perf_study.py --bin "$work/bin/solidtex" --work "$work/sweep" \
    --lengths 0.4,0.28,0.2,0.14,0.1,0.07,0.05 --peer-min-l 0.05 >"$work/sweep/log.txt" 2>&1 &
sweep=$!
python3 scripts/perf_study.py --bin "$work/bin/solidtex" --work "$work/top" \
    --lengths 0.028 --peer-min-l 0 >"$work/top/log.txt" 2>&1 &
top=$!
python3 scripts/model_matrix.py --bin "$work/bin/solidtex" --work "$work/matrix" --update-doc \
    >"$work/matrix/log.txt" 2>&1 &
matrix=$!

wait "$sweep" "$top" "$matrix"
python3 scripts/perf_study.py --plot-only --work "$work/sweep" --merge "$work/top/results.json" \
    --update-doc
