#!/usr/bin/env bash
# Starts the sprl node graph (update, K environment nodes, policy, curriculum) as separate
# processes over DDS with a parameter file, prints where the logs go, and stops everything
# cleanly on Ctrl-C or when the run ends. Used by gate.sh, reacher.sh, reacher-obstacle.sh.
#
#   launch_scripts/graph.sh --setting gate-precision [--envs K | --remote-envs K] [--seed N]
#                           [--domain D] [--out DIR] [--run-id ID] [--record BAG]
#                           [-- ROS ARGS FOR EVERY NODE...]
#
#   --setting NAME  a file of launch_scripts/params/ (without .yaml), or a path to a .yaml
#   --envs K        environment nodes sharing the episodes (default 1)
#   --remote-envs K the learner only: no environment node here; the policy node waits for
#                   environment_0..K-1, started on other hosts by launch_scripts/worker.sh
#                   (README.md, "Workers on other hosts")
#   --seed N        the run's seed (default 1)
#   --domain D      ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else 0)
#   --out DIR       run directory of the update node (default runs/<setting>-seed<N>-dds)
#   --run-id ID     the run id every message carries (default <setting>-seed<N>)
#   --record BAG    also start the recorder node, recording every topic to the bag directory BAG
#   after --         extra ROS arguments for every node, e.g. -p update.iterations:=20
#
# Binaries: $SPRL_BIN_DIR, else target/release, else target/debug (built with
# `cargo build --release -p sprl-nodes --bins` if none is there).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
me="graph.sh"
# shellcheck source=lib.sh
source "$here/lib.sh"

setting="gate-precision"
envs=1
remote=""
seed=1
domain="${ROS_DOMAIN_ID:-0}"
out=""
run_id=""
record=""
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --setting) setting="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --remote-envs) remote="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --run-id) run_id="$2"; shift 2 ;;
    --record) record="$2"; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,23p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "graph.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

resolve_setting "$setting"
[[ "$envs" =~ ^[1-9][0-9]*$ ]] || { echo "graph.sh: --envs must be a positive integer" >&2; exit 2; }
[[ -z "$remote" || "$remote" =~ ^[1-9][0-9]*$ ]] || { echo "graph.sh: --remote-envs must be a positive integer" >&2; exit 2; }
run_id="${run_id:-$name-seed$seed}"
out="${out:-$root/runs/$name-seed$seed-dds}"

find_bins update curriculum ${record:+recorder}

logs="$out/logs"
mkdir -p "$logs"
export ROS_DOMAIN_ID="$domain"
common=(--ros-args --params-file "$params" -p "seed:=$seed" -p "run_id:=$run_id" "${extra[@]}")

pids=()
names=()
start() { # name binary [args...]
  local name="$1" binary="$2"; shift 2
  "$bin/$binary" "${common[@]}" -r "__node:=$name" "$@" >"$logs/$name.log" 2>&1 &
  pids+=("$!")
  names+=("$name")
}

on_signal() {
  echo "graph.sh: stopping the graph"
  stop_all
  exit 130
}
trap on_signal INT TERM
trap stop_all EXIT

# Each node waits before its first sample for the nodes that read what it publishes
# (-p wait_for_nodes:=[...]); with --record for the recorder too, so that nothing goes
# unrecorded. The update node goes first (its pid is waited for below).
also=""
[[ -n "$record" ]] && also=", recorder"
start update update -p "out:=$out" -p "wait_for_nodes:=[${also#, }]"
[[ -n "$record" ]] && start recorder recorder -p "bag:=$record"
readers="update"
local_envs="$envs"
if [[ -n "$remote" ]]; then local_envs=0; envs="$remote"; fi
for ((k = 0; k < envs; k++)); do readers="$readers, environment_$k"; done
for ((k = 0; k < local_envs; k++)); do
  start "environment_$k" environment -p "worker_index:=$k" -p "workers:=$envs" \
    -p "wait_for_nodes:=[update$also]"
done
start policy policy -p "wait_for_nodes:=[$readers$also]"
start curriculum curriculum -p "wait_for_nodes:=[policy$also]"

if [[ -n "$remote" ]]; then
  echo "graph.sh: $name, seed $seed, run id $run_id, domain $domain, $envs environment node(s) on other hosts"
  rec=""
  [[ -n "$record" ]] && rec=" --recorder"
  echo "graph.sh: start them with launch_scripts/worker.sh --setting $setting --seed $seed --domain $domain --run-id $run_id --workers $envs --first I --envs K$rec"
else
  echo "graph.sh: $name, seed $seed, run id $run_id, domain $domain, $envs environment node(s)"
fi
for i in "${!pids[@]}"; do echo "graph.sh:   ${names[$i]} pid ${pids[$i]}"; done
echo "graph.sh: logs in $logs; metrics in $out/metrics.csv"
if [[ -n "$record" ]]; then echo "graph.sh: recording to $record"; fi

status=0
wait "${pids[0]}" || status=$?
if [[ $status -eq 0 ]]; then
  # The other nodes stop by themselves once they see the last summary.
  for _ in $(seq 1 100); do
    alive=0
    for pid in "${pids[@]:1}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [[ $alive -eq 0 ]] && break
    sleep 0.1
  done
  echo "graph.sh: run finished; metrics in $out/metrics.csv"
else
  echo "graph.sh: the update node failed (exit $status); see $logs/update.log" >&2
fi
stop_all
exit "$status"
