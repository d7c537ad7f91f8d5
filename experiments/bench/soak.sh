#!/usr/bin/env bash
# Soak over DDS: the node graph (launch_scripts/graph.sh: update, ENVS environment nodes,
# policy, curriculum, and the recorder writing a bag) runs SETTING for ITERATIONS updates, and
# every SAMPLE seconds this prints each node's resident memory (VmRSS of /proc/PID/status) with
# the iteration the run has reached. At the end it prints, per node, the resident memory at
# the first sample past 10 % of the run and at the last sample, and the growth between them
# per 1,000 iterations; then the bag's size, `sprl bag verify` of the bag, and whether the
# graph's metrics.csv equals the in-process run's (`sprl train --no-record`, same seed).
#
# Usage: experiments/bench/soak.sh [ITERATIONS] [ENVS] [SAMPLE] [SETTING]
#   defaults: 5000 3 5 gate-precision; DOMAIN (default 141) is the DDS domain, SEED (1) the
#   seed; SPRL_BIN_DIR the directory of the release binaries (built if not given).
set -euo pipefail
iterations="${1:-5000}"
envs="${2:-3}"
sample="${3:-5}"
setting="${4:-gate-precision}"
domain="${DOMAIN:-141}"
seed="${SEED:-1}"
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
if [[ -z "${SPRL_BIN_DIR:-}" ]]; then
  cargo build --release --quiet -p sprl-nodes --bins -p sprl
  export SPRL_BIN_DIR="$root/target/release"
fi
sprl="$SPRL_BIN_DIR/sprl"
[[ -x "$sprl" ]] || { echo "soak.sh: no sprl binary in $SPRL_BIN_DIR" >&2; exit 2; }
work="$(mktemp -d)"
echo "soak.sh: $setting, $iterations iterations, $envs environment nodes, seed $seed, domain $domain, in $work"
echo "soak.sh: uptime before: $(uptime)"

launch="$work/launch.log"
ROS_DOMAIN_ID="$domain" "$root/launch_scripts/graph.sh" --setting "$setting" --envs "$envs" \
  --seed "$seed" --domain "$domain" --out "$work/run" --record "$work/bag" \
  -- -p "update.iterations:=$iterations" >"$launch" 2>&1 &
graph=$!
trap 'kill -TERM $graph 2>/dev/null || true; wait $graph 2>/dev/null || true' EXIT

# The nodes' pids, as graph.sh prints them.
declare -A pid
for _ in $(seq 1 100); do
  grep -q "logs in" "$launch" 2>/dev/null && break
  sleep 0.1
done
while read -r name p; do pid[$name]="$p"; done < <(sed -n 's/^graph.sh:   \([a-z_0-9]*\) pid \([0-9]*\)$/\1 \2/p' "$launch")
names=$(printf '%s\n' "${!pid[@]}" | sort)
[[ -n "$names" ]] || { cat "$launch" >&2; echo "soak.sh: graph.sh printed no pids" >&2; exit 1; }

rss_kib() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || true; }
iteration() { tail -n 1 "$work/run/metrics.csv" 2>/dev/null | cut -d, -f1 | grep -E '^[0-9]+$' || echo -; }
samples="$work/samples.tsv"
printf 'seconds\titeration' | tee "$samples"
for n in $names; do printf '\t%s_MiB' "$n"; done | tee -a "$samples"
echo | tee -a "$samples"
start=$(date +%s)
while kill -0 "$graph" 2>/dev/null; do
  row="$(( $(date +%s) - start ))\t$(iteration)"
  for n in $names; do
    k="$(rss_kib "${pid[$n]}")"
    if [[ -n "$k" ]]; then row="$row\t$(awk -v k="$k" 'BEGIN {printf "%.1f", k / 1024}')"; else row="$row\t-"; fi
  done
  printf "$row\n" | tee -a "$samples"
  sleep "$sample"
done
status=0
wait "$graph" || status=$?
trap - EXIT
echo "soak.sh: graph.sh exited $status after $(( $(date +%s) - start )) s"
[[ $status -eq 0 ]] || { tail -n 20 "$launch" >&2; exit 1; }

echo "soak.sh: resident memory per node, first sample past 10 % of the run against the last"
awk -F'\t' -v n="$iterations" '
  NR == 1 { for (c = 3; c <= NF; c++) name[c] = $c; cols = NF; next }
  $2 != "-" {
    for (c = 3; c <= cols; c++) if ($c != "-") {
      if (!(c in first) && $2 >= n / 10) { first[c] = $c; first_it[c] = $2 }
      last[c] = $c; last_it[c] = $2
    }
  }
  END {
    for (c = 3; c <= cols; c++) {
      if (!(c in first)) { printf "  %s: no sample past 10 %%\n", name[c]; continue }
      span = last_it[c] - first_it[c]
      growth = span > 0 ? (last[c] - first[c]) / span * 1000 : 0
      printf "  %s: %.1f MiB at iteration %d, %.1f MiB at iteration %d: %+.2f MiB per 1,000 iterations\n", \
        name[c], first[c], first_it[c], last[c], last_it[c], growth
    }
  }' "$samples"
# The recorder's own account (its last log lines): per topic the messages recorded, the samples
# that never reached it (gaps in a writer's sequence numbers) and the most samples it took at
# once, to compare with its subscription's depth (4096 per-episode, 128 for the rest).
echo "soak.sh: recorder, per topic: messages, samples missed, most samples taken at once"
sed 's/\x1b\[[0-9;]*m//g' "$work/run/logs/recorder.log" |
  sed -n 's/.* recorded topic=\([^ ]*\) messages=\([0-9]*\) missed=\([0-9]*\) largest_backlog=\([0-9]*\).*/  \1: \2 messages, \3 missed, at most \4 at once/p'
missed=$(sed 's/\x1b\[[0-9;]*m//g' "$work/run/logs/recorder.log" | grep -c ' recorded topic=.* missed=[1-9]' || true)
echo "soak.sh: bag $(du -sh "$work/bag" | cut -f1)"
"$sprl" bag verify "$work/bag" | tail -n 3
"$sprl" train --setting "$setting" --seed "$seed" --iterations "$iterations" --no-record --quiet \
  --out "$work/in-process"
if cmp -s "$work/run/metrics.csv" "$work/in-process/metrics.csv"; then
  echo "soak.sh: metrics.csv identical to the in-process run"
else
  echo "soak.sh: metrics.csv DIFFERS from the in-process run ($work/run, $work/in-process)" >&2
  exit 1
fi
if [[ "$missed" -ne 0 ]]; then
  echo "soak.sh: the recorder MISSED samples on $missed topic(s) ($work/run/logs/recorder.log)" >&2
  exit 1
fi
echo "soak.sh: uptime after: $(uptime)"
