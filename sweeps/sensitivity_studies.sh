#!/usr/bin/env bash
# Regenerate every number and figure of the "Sensitivity" sections of docs/extensions.md.
#
#   bash sweeps/sensitivity_studies.sh            # from the repository root
#   FRESH=1 bash sweeps/sensitivity_studies.sh    # delete the old results first (after a code change)
#
# Three studies, into results/<name>/ (git-ignored; an interrupted one resumes when the
# script is run again):
#   sensitivity_dmmd  gammaswarm sensitivity: Sobol' indices of 8 DMMD constants (40,960 runs)
#   obs_factor        gammaswarm sweep: obs_factor 0.5-8 (1664 runs)
#   prior_selection   gammaswarm sweep: prior means x prior_a (6912 runs)
# then sweeps/sensitivity_tables.py prints every table into results/sensitivity_tables.md
# and draws docs/figures/sensitivity/{obs_factor,prior_selection}.png; the Sobol' figures
# are copied there. About 5 minutes on 2 idle cores with Numba's cache warm (15 minutes
# when the machine is shared); WORKERS=N sets the worker processes.
source "$(dirname "$0")/common.sh"
WORKERS_ARG=()
if [ -n "${WORKERS:-}" ]; then WORKERS_ARG=(--workers "$WORKERS"); fi
mkdir -p results docs/figures/sensitivity

run() {  # run <name> <command...>: log to results/<name>.log, report the wall time
    local name=$1; shift
    if [ "${FRESH:-0}" = 1 ]; then rm -rf "results/$name"; fi
    local start; start=$(date +%s)
    "$@" > "results/$name.log" 2>&1 || { cat "results/$name.log"; exit 1; }
    echo "$name: $(( $(date +%s) - start )) s"
}

run sensitivity_dmmd "$GS" sensitivity sweeps/sensitivity_dmmd.toml --out results/sensitivity_dmmd \
    --quiet --dpi 80 "${WORKERS_ARG[@]}"
run obs_factor "$GS" sweep sweeps/obs_factor.toml --out results/obs_factor --quiet "${WORKERS_ARG[@]}"
run prior_selection "$GS" sweep sweeps/prior_selection.toml --out results/prior_selection --quiet \
    "${WORKERS_ARG[@]}"

for env in easy difficult; do
    cp "results/sensitivity_dmmd/sensitivity/sobol_$env.png" "docs/figures/sensitivity/sobol_$env.png"
done
cp results/sensitivity_dmmd/sensitivity/indices.csv docs/figures/sensitivity/indices.csv
cp results/sensitivity_dmmd/sensitivity/noise.csv docs/figures/sensitivity/noise.csv
"$PY" sweeps/sensitivity_tables.py results docs/figures > results/sensitivity_tables.md
echo "tables: results/sensitivity_tables.md"
ls -l docs/figures/sensitivity/
