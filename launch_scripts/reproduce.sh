#!/usr/bin/env bash
# Regenerates docs/results.md's evidence: the gate experiments of thesis 5.1 (SPRL vs
# C-REPS, "precision" and "global", thesis and authors' variants), their summary tables
# and figures, copied to docs/figures/<setting>/.
#
# Usage: launch_scripts/reproduce.sh [SEEDS] [JOBS]
#   SEEDS  seeds per algorithm (default 20; the thesis used 50)
#   JOBS   runs trained at the same time (default: all cores)
# Environment: RESULTS (default results/) holds the run directories; an interrupted call
# resumes where it stopped (finished seeds are kept). SETTINGS (space-separated) narrows
# the list. SPRL=path runs that sprl binary instead of building one (e.g. a frozen copy, so
# that every seed of an experiment comes from the same build).
#
# Measured on this machine (2 cores shared with other work): see docs/results.md.
set -euo pipefail
cd "$(dirname "$0")/.."

SEEDS="${1:-20}"
JOBS="${2:-$(nproc)}"
RESULTS="${RESULTS:-results}"
SETTINGS=(${SETTINGS:-gate-precision gate-global gate-precision-authors gate-global-authors})

if [ -z "${SPRL:-}" ]; then
    cargo build --release --bin sprl
    SPRL="${CARGO_TARGET_DIR:-target}/release/sprl"
fi

# run_setting NAME SEEDS [ARGS...]: runs the experiment (resumable) into $RESULTS/NAME, on
# the built-in setting NAME unless ARGS name one with --setting (a variant: the setting with
# -p overrides), then copies its figures, final.md and summary.csv to docs/figures/NAME/ and
# prints the table. A failed run (reported on stderr) stays unfinished; the finished ones are
# still summarised and drawn, and the next setting goes on.
run_setting() {
    local name="$1" seeds="$2" t0
    shift 2
    local args=("$@")
    [[ " ${args[*]} " == *" --setting "* ]] || args=(--setting "$name" "${args[@]}")
    t0=$(date +%s)
    if ! "$SPRL" experiment "${args[@]}" --algorithms sprl,creps \
        --seeds "$seeds" --jobs "$JOBS" --out "$RESULTS/$name" >/dev/null; then
        echo "$name: some runs failed (see above); the table counts the finished seeds"
    fi
    echo "$name: $(( $(date +%s) - t0 )) s"
    mkdir -p "docs/figures/$name"
    cp "$RESULTS/$name"/figures/*.png "$RESULTS/$name"/figures/*.svg "docs/figures/$name/"
    cp "$RESULTS/$name/final.md" "docs/figures/$name/final.md"
    cp "$RESULTS/$name/summary.csv" "docs/figures/$name/summary.csv"
    echo
    cat "$RESULTS/$name/final.md"
    echo
}

start=$(date +%s)
for setting in "${SETTINGS[@]}"; do
    run_setting "$setting" "$SEEDS"
done
echo "total: $(( $(date +%s) - start )) s for ${#SETTINGS[@]} settings x 2 algorithms x $SEEDS seeds on $JOBS jobs"

# Reacher (thesis 5.2, 5.3): docs/results-reacher.md. REACHER_SEEDS seeds per algorithm
# (default: SEEDS), on JOBS; figures, final.md and summary.csv to docs/figures/<setting>/;
# REACHER_SETTINGS narrows the list; then the episodes-per-second benchmark (one core, all cores).
REACHER_SEEDS="${REACHER_SEEDS:-$SEEDS}"
REACHER_SETTINGS=(${REACHER_SETTINGS:-reacher reacher-obstacle reacher-obstacle-authors})
start=$(date +%s)
for setting in "${REACHER_SETTINGS[@]}"; do
    run_setting "$setting" "$REACHER_SEEDS"
done
# The 3-D reacher with chapter 7's automatic alpha instead of table A.1 (REACHER_VARIANTS=""
# skips it).
if [ "${REACHER_VARIANTS-reacher-auto}" = reacher-auto ]; then
    run_setting reacher-auto "$REACHER_SEEDS" --setting reacher \
        -p 'update.alpha:={mode: auto, share: 0.15, offset: 0, cap: 5.0}'
fi
echo "total: $(( $(date +%s) - start )) s for the reacher settings x 2 algorithms x $REACHER_SEEDS seeds on $JOBS jobs"
cargo bench -p sprl-envs --bench reacher
