#!/usr/bin/env bash
# Regenerate the scorecard of docs/extensions.md ("Robots at risk"): the sweeps
# (sweeps/scorecard.toml, sweeps/skip_margin.toml), the report (table and figure) and the
# numbers the text quotes.
#
#   bash sweeps/scorecard.sh            # from the repository root
#   FRESH=1 bash sweeps/scorecard.sh    # delete results/scorecard first (after a code change)
#
# Writes results/scorecard/ (git-ignored; an interrupted sweep resumes), its report in
# results/scorecard/report/, copies the figure and the table to docs/figures/scorecard/ and
# prints the numbers of docs/extensions.md to results/scorecard_numbers.md.
source "$(dirname "$0")/common.sh"

run_sweeps scorecard skip_margin
"$GS" report results/scorecard --dpi "$DPI" --out results/scorecard/report --quiet
mkdir -p docs/figures/scorecard
cp results/scorecard/report/fig_scorecard.png results/scorecard/report/scorecard.csv docs/figures/scorecard/
"$PY" sweeps/scorecard_numbers.py results/scorecard results/skip_margin > results/scorecard_numbers.md
cp results/scorecard_numbers.md docs/figures/scorecard/numbers.md
echo "numbers: results/scorecard_numbers.md (copied to docs/figures/scorecard/numbers.md)"
