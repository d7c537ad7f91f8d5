#!/usr/bin/env bash
# Where one gate-precision-authors run (seed 1, --no-record) spends its work, by phase:
# instructions counted by valgrind's callgrind (repeatable for one binary whatever else the
# machine does; about 50 times slower than a plain run), inclusive of callees.
#
# Usage: experiments/bench/phases.sh [SETTING]   (SPRL=path runs a given sprl binary;
#   ITERATIONS=n a shorter run, KEEP=file keeps the annotated profile there)
set -euo pipefail
setting="${1:-gate-precision-authors}"
cd "$(dirname "$0")/../.."
if [ -n "${SPRL:-}" ]; then
  sprl="$SPRL"
else
  cargo build --release --quiet -p sprl
  sprl="$PWD/target/release/sprl"
fi
command -v valgrind >/dev/null || { echo "phases.sh needs valgrind (callgrind)" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
valgrind --tool=callgrind --callgrind-out-file="$work/cg.out" \
  "$sprl" train --setting "$setting" ${ITERATIONS:+--iterations "$ITERATIONS"} --seed 1 \
  --no-record --quiet --out "$work/run" \
  >"$work/log" 2>&1 || { tail -20 "$work/log" >&2; exit 1; }
# Annotated from outside the checkout: inside it, callgrind_annotate finds the sources and
# splits each function's count over the files its inlined code came from.
(cd "$work" && callgrind_annotate --inclusive=yes --threshold=100 cg.out) >"$work/annotated" \
  2>/dev/null
[ -n "${KEEP:-}" ] && cp "$work/annotated" "$KEEP"
# One line per phase: the inclusive count of the first of its symbols that the profile has
# (the compiler inlines some functions in one build and not in another), as printed by
# callgrind_annotate.
phase() {
  local name="$1" count="" symbol
  shift
  for symbol in "$@"; do
    # the largest count among the symbol's lines (inlined pieces have lines of their own)
    count=$(grep -F "$symbol [" "$work/annotated" \
      | awk '{ gsub(",", "", $1); if ($1 + 0 > m) m = $1 + 0 } END { if (m > 0) printf "%.0f", m }' \
      || true)
    [ -n "$count" ] && break
  done
  if [ -z "$count" ]; then
    echo "phase $name: none of the symbols $* in the profile" >&2
    exit 1
  fi
  awk -v name="$name" -v n="$count" 'BEGIN { printf "%-34s %8.2f G\n", name, n / 1e9 }'
}
echo "$setting, seed 1, instructions by phase (inclusive):"
phase "whole run" "sprl_core::runner::train_from"
phase "update" "sprl_core::roles::UpdateRole::ingest"
phase "  dual" "sprl_core::dual::sprl::SprlDual::solve_from"
phase "    warm Newton on the whole dual" "sprl_core::dual::context_search::ContextSearch::joint"
# optim::minimize serves only the alpha = 0 limit (solve_alpha_zero itself is inlined).
phase "    alpha = 0 limit" "sprl_core::optim::minimize"
phase "  refit" "sprl_core::refit::refit_joint"
phase "evaluation" "sprl_core::roles::Evaluator::evaluate_traced" \
  "sprl_core::roles::Evaluator::evaluate"
# The episodes go through Helpers::map (EnvironmentRole::execute_all is inlined into it or not).
phase "training rollouts" "sprl_core::roles::EnvironmentRole::execute_all" \
  "sprl_core::helper::Helpers::map"
phase "policy sampling" "sprl_core::roles::PolicyRole::request"
