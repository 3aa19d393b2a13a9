#!/usr/bin/env bash
# Regenerate every number and figure of docs/extensions.md, "Hazard worlds".
#
#   bash sweeps/worlds.sh             # from the repository root
#   FRESH=1 bash sweeps/worlds.sh     # delete results/<sweep> first (after a code change)
#
# Runs five sweeps into results/<name>/ (git-ignored; an interrupted sweep resumes where it
# stopped when the command is run again): paper.toml (the paired dmmd-baseline comparison;
# shared with sweeps/reproduce.sh), world_weibull, world_weibull_samples, world_swap and
# world_noise. Then sweeps/world_tables.py prints the document's tables into
# results/world_tables.md and writes the figures (PNG) and tables (CSV) into
# docs/figures/worlds/. 9,648 runs; about 3 minutes on 2 shared cores once Numba's cache
# is warm.
source "$(dirname "$0")/common.sh"

SWEEPS="paper world_weibull world_weibull_samples world_swap world_noise"
run_sweeps $SWEEPS

"$PY" sweeps/world_tables.py results docs/figures > results/world_tables.md
echo "tables: results/world_tables.md"
ls -l docs/figures/worlds/
