#!/usr/bin/env bash
# Whether two sprl builds compute the same runs, bit for bit: metrics.csv and policy.json
# compared byte for byte on every built-in setting with each algorithm its parameter file
# supports (seed 3; the reacher settings for 60 iterations), one line per pair. A change that
# claims to keep results (a faster kernel, another thread layout) must print `same` on every
# line. Exits 1 on any difference.
#
# Usage: experiments/bench/identical.sh OLD_SPRL NEW_SPRL
#   WORKERS=n runs NEW_SPRL with --workers n (OLD_SPRL always with 1): results must not
#   depend on the worker count either
set -uo pipefail
old="$1"
new="$2"
workers="${WORKERS:-1}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail=0
for pair in gate-precision:sprl gate-precision:creps gate-precision:sprl-kl-bound \
  gate-precision:sprl-wasserstein gate-global:sprl gate-global:creps gate-global:sprl-kl-bound \
  gate-global:sprl-wasserstein gate-precision-authors:sprl gate-precision-authors:creps \
  gate-global-authors:sprl gate-global-authors:creps reacher:sprl reacher:creps \
  reacher-obstacle:sprl reacher-obstacle:creps reacher-obstacle-authors:sprl \
  reacher-obstacle-authors:creps reacher-obstacle-authors:sprl-kl-bound \
  reacher-obstacle-authors:sprl-wasserstein; do
  setting="${pair%%:*}"
  algorithm="${pair#*:}"
  iterations=()
  case "$setting" in reacher*) iterations=(--iterations 60) ;; esac
  for build in old new; do
    if [ "$build" = old ]; then bin="$old" w=1; else bin="$new" w="$workers"; fi
    out="$work/$build-$setting-$algorithm"
    if ! "$bin" train --setting "$setting" --algorithm "$algorithm" --seed 3 "${iterations[@]}" \
      --workers "$w" --no-record --quiet --out "$out" >"$out.log" 2>&1; then
      echo "FAILED $build $setting $algorithm: $(head -1 "$out.log")"
      fail=1
    fi
  done
  if cmp -s "$work/old-$setting-$algorithm/metrics.csv" "$work/new-$setting-$algorithm/metrics.csv" \
    && cmp -s "$work/old-$setting-$algorithm/policy.json" "$work/new-$setting-$algorithm/policy.json"; then
    echo "same $setting $algorithm"
  else
    echo "DIFF $setting $algorithm"
    fail=1
  fi
done
exit "$fail"
