#!/usr/bin/env bash
# Regenerate the scorecard of docs/extensions.md ("Robots at risk"): the sweep, its report
# (table and figure), and the numbers the text quotes.
#
#   bash sweeps/scorecard.sh            # from the repository root
#   FRESH=1 bash sweeps/scorecard.sh    # delete results/scorecard first (after a code change)
#
# Writes results/scorecard/ (git-ignored; an interrupted sweep resumes), its report in
# results/scorecard/report/, copies the figure and the table to docs/figures/scorecard/ and
# prints the numbers of docs/extensions.md to results/scorecard_numbers.md.
set -euo pipefail
cd "$(dirname "$0")/.."
GS=${GAMMASWARM:-gammaswarm}
PY=${PYTHON:-python}
DPI=${DPI:-90}

if [ "${FRESH:-0}" = 1 ]; then rm -rf results/scorecard; fi
mkdir -p results
start=$(date +%s)
"$GS" sweep sweeps/scorecard.toml --out results/scorecard --quiet > results/scorecard.log 2>&1 \
    || { cat results/scorecard.log; exit 1; }
echo "sweep scorecard: $(( $(date +%s) - start )) s"
"$GS" report results/scorecard --dpi "$DPI" --out results/scorecard/report --quiet
mkdir -p docs/figures/scorecard
cp results/scorecard/report/fig_scorecard.png results/scorecard/report/scorecard.csv docs/figures/scorecard/
"$PY" sweeps/scorecard_numbers.py results/scorecard > results/scorecard_numbers.md
cp results/scorecard_numbers.md docs/figures/scorecard/numbers.md
echo "numbers: results/scorecard_numbers.md (copied to docs/figures/scorecard/numbers.md)"
