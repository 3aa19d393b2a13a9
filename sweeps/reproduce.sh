#!/usr/bin/env bash
# Regenerate every number and figure of docs/reproduction.md.
#
#   bash sweeps/reproduce.sh            # from the repository root
#   FRESH=1 bash sweeps/reproduce.sh    # delete results/<sweep> first (after a code change)
#
# Each sweep writes results/<name>/ (git-ignored; an interrupted sweep resumes where it
# stopped when the command is run again). The reports go to results/<name>/report/; the
# figures that docs/reproduction.md embeds are copied to docs/figures/<name>/. The tables
# of the document are printed by sweeps/reproduction_tables.py into
# results/reproduction_tables.md; those of the second reading study (the claims table,
# one column per preset) are written by sweeps/claims.py into docs/figures/claims/ and
# spliced into docs/reproduction.md between its "<!-- generated: NAME -->" and
# "<!-- end generated -->" lines. About 8-10 minutes on 2 cores once Numba's cache is
# warm (study_adoption.toml, 27648 runs, takes most: ~3 CPU-minutes).
source "$(dirname "$0")/common.sh"

SWEEPS="paper paper_literal study_readings study_timescale study_levers exposure exposure_timescale interarrival
        paper_text paper_fitted study_adoption study_baseline study_drops"
run_sweeps $SWEEPS

# The report of each grid: summary table, Fig. 2a/2b (typical run resimulated with its
# samples), Fig. 2c, Fig. 3a/3b, Fig. 3c.
for name in paper paper_literal paper_text paper_fitted; do
    "$GS" report "results/$name" --resimulate --dpi "$DPI" --out "results/$name/report" --quiet
done

copy() {  # copy <sweep> <figure>...: the embedded figures only
    local name=$1; shift
    mkdir -p "docs/figures/$name"
    for f in "$@"; do cp "results/$name/report/$f" "docs/figures/$name/$f"; done
    cp "results/$name/report/summary.csv" "docs/figures/$name/summary.csv"
    if [ -f "results/$name/report/interarrival.csv" ]; then
        cp "results/$name/report/interarrival.csv" "docs/figures/$name/interarrival.csv"
    fi
}
copy paper fig2ab_interarrival_easy.png fig2ab_interarrival_difficult.png fig2c_events.png \
    fig3ab_accuracy_easy.png fig3ab_accuracy_difficult.png fig3c_accuracy_over_time_easy.png
copy paper_literal fig2ab_interarrival_easy.png fig3ab_accuracy_easy.png \
    fig3ab_accuracy_difficult.png fig3c_accuracy_over_time_easy.png
for name in paper_text paper_fitted; do
    copy "$name" fig2c_events.png fig3ab_accuracy_easy.png fig3ab_accuracy_difficult.png \
        fig3c_accuracy_over_time_easy.png
done

# Every table of docs/reproduction.md, and docs/figures/exposure/estimators.png.
"$PY" sweeps/reproduction_tables.py results docs/figures > results/reproduction_tables.md
echo "tables: results/reproduction_tables.md"

# The claims per preset and the second reading study: docs/figures/claims/*.md, *.csv,
# *.png, spliced into docs/reproduction.md.
"$PY" sweeps/claims.py results docs/figures/claims --splice docs/reproduction.md
ls -l docs/figures/*/*.png
