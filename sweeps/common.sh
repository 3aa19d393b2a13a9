# Sourced by the study scripts of sweeps/ (reproduce.sh, worlds.sh, scorecard.sh,
# sensitivity_studies.sh): the commands they use and the loop that runs sweep files.
#
#   GAMMASWARM=... PYTHON=... DPI=...   override the gammaswarm command, the Python that
#                                       runs the table scripts, and the figures' DPI
#   FRESH=1                             delete each sweep's results first
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
GS=${GAMMASWARM:-gammaswarm}
PY=${PYTHON:-python}
DPI=${DPI:-90}
mkdir -p results

# run_sweeps NAME...: sweeps/NAME.toml into results/NAME (resumes; the log goes to
# results/NAME.log and is printed if the sweep fails), one timing line per sweep
run_sweeps() {
    local name start
    for name in "$@"; do
        if [ "${FRESH:-0}" = 1 ]; then rm -rf "results/$name"; fi
        start=$(date +%s)
        "$GS" sweep "sweeps/$name.toml" --out "results/$name" --quiet > "results/$name.log" 2>&1 \
            || { cat "results/$name.log"; exit 1; }
        echo "sweep $name: $(( $(date +%s) - start )) s"
    done
}
