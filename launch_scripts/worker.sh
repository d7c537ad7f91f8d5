#!/usr/bin/env bash
# Starts K environment nodes on this host for a learner on another host (the update, policy
# and curriculum nodes, started there with `graph.sh --remote-envs N`), prints where the logs
# go, and stops them on Ctrl-C; they end by themselves after the run's last summary.
#
#   launch_scripts/worker.sh --setting NAME [--envs K] [--first I] [--workers N] [--seed S]
#                            [--domain D] [--run-id ID] [--peer ADDR] [--interface DEV]
#                            [--recorder] [--log-dir DIR] [-- ROS ARGS FOR EVERY NODE...]
#
#   --setting NAME   as given to graph.sh: a file of launch_scripts/params/ or a .yaml path
#   --envs K         environment nodes on this host (default 1)
#   --first I        the first one's worker index: they are environment_I..environment_{I+K-1}
#                    (default 0)
#   --workers N      environment nodes in the whole graph, on every host (default I+K); the
#                    same on every host and equal to the learner's --remote-envs
#   --seed S         the run's seed, as given to graph.sh (default 1)
#   --domain D       ROS_DOMAIN_ID, as the learner's (default: $ROS_DOMAIN_ID, else 0)
#   --run-id ID      the learner's run id (default <setting>-seed<S>, graph.sh's default)
#   --peer ADDR      the learner's IPv4 address: checked to be on a directly attached subnet
#                    (no gateway), since DDS discovery is multicast with TTL 1
#   --interface DEV  the interface towards the learner: checked to be up, multicast-capable
#                    and to have an IPv4 address (default: the one the route to --peer uses)
#   --recorder       the learner records (graph.sh --record): wait for its subscription too
#   --log-dir DIR    where the node logs go (default runs/<setting>-seed<S>-worker-I/logs)
#   after --         extra ROS arguments for every node (as graph.sh's)
#
# Discovery: rustdds 0.15 finds participants on other hosts only by SPDP multicast
# (239.255.0.1, TTL 1, sent on every multicast-capable interface); it has no unicast peer
# list. Learner and workers must share a link (one subnet, multicast not filtered).
# Binaries: $SPRL_BIN_DIR, else target/release, else target/debug.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
me="worker.sh"
# shellcheck source=lib.sh
source "$here/lib.sh"

setting=""
envs=1
first=0
workers=""
seed=1
domain="${ROS_DOMAIN_ID:-0}"
run_id=""
peer=""
iface=""
recorder=0
logs=""
extra=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --setting) setting="$2"; shift 2 ;;
    --envs) envs="$2"; shift 2 ;;
    --first) first="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --run-id) run_id="$2"; shift 2 ;;
    --peer) peer="$2"; shift 2 ;;
    --interface) iface="$2"; shift 2 ;;
    --recorder) recorder=1; shift ;;
    --log-dir) logs="$2"; shift 2 ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,30p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "worker.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

fail() { echo "worker.sh: $*" >&2; exit 2; }
[[ -n "$setting" ]] || fail "--setting is required (the learner's)"
resolve_setting "$setting"
[[ "$envs" =~ ^[1-9][0-9]*$ ]] || fail "--envs must be a positive integer"
[[ "$first" =~ ^[0-9]+$ ]] || fail "--first must be a non-negative integer"
workers="${workers:-$((first + envs))}"
[[ "$workers" =~ ^[1-9][0-9]*$ ]] || fail "--workers must be a positive integer"
[[ $((first + envs)) -le $workers ]] || fail "environment_$((first + envs - 1)) is beyond --workers $workers"
run_id="${run_id:-$name-seed$seed}"

# The link towards the learner.
if [[ -n "$peer" ]]; then
  route="$(ip -4 route get "$peer" 2>&1)" || fail "no route to --peer $peer: $route"
  if [[ "$route" == *" via "* ]]; then
    fail "the route to $peer goes through a gateway ($route): DDS discovery here is multicast with TTL 1 and does not cross routers; put learner and workers on one subnet"
  fi
  routed="$(sed -n 's/.* dev \([^ ]*\).*/\1/p' <<<"$route" | head -1)"
  if [[ -n "$iface" && "$routed" != "$iface" ]]; then
    fail "the route to $peer uses $routed, not --interface $iface"
  fi
  iface="${iface:-$routed}"
fi
if [[ -n "$iface" ]]; then
  link="$(ip -o link show dev "$iface" 2>&1)" || fail "no interface $iface: $link"
  [[ "$link" == *"MULTICAST"* ]] || fail "$iface is not multicast-capable (ip link set $iface multicast on): DDS discovery needs it"
  [[ "$link" == *"LOWER_UP"* ]] || fail "$iface is down or has no carrier"
  addr="$(ip -4 -o addr show dev "$iface" | awk '{print $4}' | head -1)"
  [[ -n "$addr" ]] || fail "$iface has no IPv4 address (rustdds announces IPv4 locators only)"
  echo "worker.sh: towards the learner on $iface ($addr)${peer:+, learner $peer}"
fi

# rustdds sends some discovery traffic to 239.255.0.1 without naming an interface: without a
# route for it (a default route, or 224.0.0.0/4) those sends fail and discovery is slow.
ip -4 route get 239.255.0.1 >/dev/null 2>&1 \
  || fail "no route for multicast (239.255.0.1): add a default route or ip route add 224.0.0.0/4 dev ${iface:-DEV}"

find_bins environment

logs="${logs:-$root/runs/$name-seed$seed-worker-$first/logs}"
mkdir -p "$logs"
export ROS_DOMAIN_ID="$domain"
common=(--ros-args --params-file "$params" -p "seed:=$seed" -p "run_id:=$run_id" "${extra[@]}")
waits="update"
[[ $recorder -eq 1 ]] && waits="update, recorder"

pids=()
for ((k = first; k < first + envs; k++)); do
  "$bin/environment" "${common[@]}" -r "__node:=environment_$k" -p "worker_index:=$k" \
    -p "workers:=$workers" -p "wait_for_nodes:=[$waits]" >"$logs/environment_$k.log" 2>&1 &
  pids+=("$!")
  echo "worker.sh:   environment_$k pid $! (worker $k of $workers)"
done
echo "worker.sh: $name, seed $seed, run id $run_id, domain $domain; logs in $logs"

trap 'echo "worker.sh: stopping"; stop_all; exit 130' INT TERM
trap stop_all EXIT

status=0
for i in "${!pids[@]}"; do
  s=0
  wait "${pids[$i]}" || s=$?
  if [[ $s -ne 0 ]]; then
    echo "worker.sh: environment_$((first + i)) failed (exit $s); see $logs/environment_$((first + i)).log" >&2
    status=$s
  fi
done
[[ $status -eq 0 ]] && echo "worker.sh: the run is over"
exit "$status"
