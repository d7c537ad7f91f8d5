#!/usr/bin/env bash
# Side by side on this machine, in one command: the authors' Python (psclklnk/self-paced-rl,
# run_experiment.py) on the gate "precision" setting with SPRL, one seed, against
# `sprl train --setting gate-precision-authors` and `--setting gate-precision` (release build,
# --no-record), in turn, PAIRS rounds. Prints each pair's wall times and the ratios' median and
# range.
#
# Usage: experiments/bench/side_by_side.sh AUTHORS_CHECKOUT AUTHORS_PYTHON [PAIRS]
#   AUTHORS_CHECKOUT: a checkout of https://github.com/psclklnk/self-paced-rl (not in this repo)
#   AUTHORS_PYTHON: a python with numpy, scipy, matplotlib and scikit-learn
#   SPRL=path runs a given sprl binary instead of building the release one
#   WORKERS=n runs sprl with --workers n (default 2: this machine's cores; the authors' numpy
#   uses its default threads too)
#   RUNS=n runs each sprl setting n times per pair (default 5), in turn after the authors' run,
#   and takes the median: a one-second run catches the machine's moments (0.63 to 1.12 s for
#   the same run within minutes), the authors' minute-and-a-half run averages over them
# The authors' run_experiment.py imports mpi4py, cma and tensorflow, which the gate runs with
# SPRL never use: stand-in modules for those three are put first on the path, and np.float
# (removed in numpy 2) is set to float before the import (shared/NOTES.md).
set -euo pipefail
authors="$(cd "$1" && pwd)"
python="$2"
pairs="${3:-3}"
workers="${WORKERS:-2}"
runs="${RUNS:-5}"
cd "$(dirname "$0")/../.."
if [ -n "${SPRL:-}" ]; then
  sprl="$SPRL"
else
  cargo build --release --quiet -p sprl
  sprl="$PWD/target/release/sprl"
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/stubs/mpi4py"
cat >"$work/stubs/mpi4py/__init__.py" <<'PY'
class _Comm:
    def Get_rank(self):
        return 0
    def Get_size(self):
        return 1
class MPI:
    COMM_WORLD = _Comm()
PY
echo "" >"$work/stubs/cma.py"
echo "" >"$work/stubs/tensorflow.py"
cat >"$work/authors.py" <<'PY'
import sys
import numpy as np
np.float = float
sys.argv = ["run_experiment.py"]
import run_experiment
import sprl.environments as environments
env = environments.get("gate", cores=1)
env.set_setting("precision")
run_experiment.run_experiment(env, 0, False, "sprl")
PY
now() { date +%s.%N; }
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR]=$1} END {print (NR % 2) ? v[(NR+1)/2] : (v[NR/2]+v[NR/2+1])/2}'; }
printf '%-6s %-12s %-12s %-12s %-10s %-10s\n' pair authors_s gp_authors_s gp_s ratio_a ratio_t
ratios_a=(); ratios_t=()
for i in $(seq 1 "$pairs"); do
  t0=$(now)
  (cd "$work" && PYTHONPATH="$work/stubs:$authors" "$python" "$work/authors.py" >"$work/authors.log" 2>&1) \
    || { tail -20 "$work/authors.log" >&2; exit 1; }
  t1=$(now)
  a=$(echo "$t1 - $t0" | bc -l)
  # each sprl setting RUNS times, in turn, beside this authors' run: the median of its runs
  times_a=(); times_t=()
  for r in $(seq 1 "$runs"); do
    for s in gate-precision-authors gate-precision; do
      out="$work/$s-$i-$r"
      s0=$(now)
      "$sprl" train --setting "$s" --seed 1 --no-record --quiet --workers "$workers" --out "$out" \
        >"$out.log" 2>&1 || { tail -5 "$out.log" >&2; exit 1; }
      s1=$(now)
      rm -rf "$out"
      if [ "$s" = gate-precision-authors ]; then
        times_a+=("$(echo "$s1 - $s0" | bc -l)")
      else
        times_t+=("$(echo "$s1 - $s0" | bc -l)")
      fi
    done
  done
  b=$(median "${times_a[@]}"); c=$(median "${times_t[@]}")
  ra=$(echo "$a / $b" | bc -l); rt=$(echo "$a / $c" | bc -l)
  ratios_a+=("$ra"); ratios_t+=("$rt")
  printf '%-6s %-12.2f %-12.3f %-12.3f %-10.1f %-10.1f\n' "$i" "$a" "$b" "$c" "$ra" "$rt"
done
summary() { printf '%s\n' "$@" | sort -g | awk -v m="$(median "$@")" '{v[NR]=$1} END {printf "median %.1f, range %.1f to %.1f", m, v[1], v[NR]}'; }
echo "authors / gate-precision-authors: $(summary "${ratios_a[@]}")"
echo "authors / gate-precision:         $(summary "${ratios_t[@]}")"
echo "sprl --workers $workers, the median of $runs runs per setting and pair"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
