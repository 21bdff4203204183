#!/usr/bin/env bash
# Copies what a live run of this calibration needs to go on into this folder: each finished
# run's scenario.json, summary.json and peaks.csv; an interrupted run's scenario.json, its
# progress.json and the history.csv of each test it finished (a resumed calibration keeps
# those tests); and iterations.csv.  Usage: keep.sh [LIVE]  (default /work/runs/cal-cg-mid)
set -euo pipefail
src="${1:-/work/runs/cal-cg-mid}"
dst="$(cd "$(dirname "$0")" && pwd)"
for d in "$src"/runs/run-*; do
  n=$(basename "$d")
  if [ -f "$d/summary.json" ] && grep -q '"status": "completed"' "$d/summary.json"; then
    rm -rf "${dst:?}/runs/$n" && mkdir -p "$dst/runs/$n"
    cp "$d/scenario.json" "$d/summary.json" "$dst/runs/$n/"
    [ -f "$d/peaks.csv" ] && cp "$d/peaks.csv" "$dst/runs/$n/"
    echo "kept $n (finished)"
  elif [ -f "$d/progress.json" ]; then
    rm -rf "${dst:?}/runs/$n" && mkdir -p "$dst/runs/$n"
    cp "$d/scenario.json" "$d/progress.json" "$dst/runs/$n/"
    for t in $(python3 -c "import json,sys; [print(t['folder']) for t in json.load(open(sys.argv[1]))['tests']]" "$d/progress.json"); do
      mkdir -p "$dst/runs/$n/$t" && cp "$d/$t/history.csv" "$dst/runs/$n/$t/"
    done
    echo "kept $n (interrupted: $(ls -d "$dst/runs/$n"/test* 2>/dev/null | wc -l) tests done)"
  fi
done
[ -f "$src/iterations.csv" ] && cp "$src/iterations.csv" "$dst/"
