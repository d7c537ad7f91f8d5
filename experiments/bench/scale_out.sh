#!/usr/bin/env bash
# Scale-out over DDS across simulated hosts: the learner (update, policy, curriculum nodes,
# `launch_scripts/graph.sh --remote-envs K`) in one Linux network namespace, K environment
# nodes (`launch_scripts/worker.sh`, one per namespace) in K others, all on one bridge in a
# hub namespace of their own (README.md, "Workers on other hosts"). For K in KS it runs
# reacher-obstacle (where the environment dominates) for ITERATIONS updates, seed 1, and
# prints:
#   - episodes per second over the updates: (ITERATIONS - 1) x episodes per iteration, over
#     the time from the update node's first `updated` log line to its last (the pre-fill
#     iterations before the first update are left out);
#   - the wall time per iteration over the same span;
#   - the learner's per-iteration time: CPU seconds (user + system) of the update node,
#     and of the policy and curriculum nodes, over their whole run (start-up, discovery,
#     pre-fill and updates), divided by ITERATIONS: an upper bound of their cost per update;
#   - `uptime` before and after each run.
# Every run's metrics.csv is checked to be identical to the first's (and they are printed if
# not). Needs root (namespaces), `ip` and the release node binaries (built if missing).
#
# Usage: experiments/bench/scale_out.sh [ITERATIONS] [KS] [SETTING]
#   defaults: 10 "1 2 4" reacher-obstacle; DOMAIN (default 133) is the DDS domain.
set -euo pipefail
iterations="${1:-10}"
ks="${2:-1 2 4}"
setting="${3:-reacher-obstacle}"
domain="${DOMAIN:-133}"
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
[[ "$(id -u)" == 0 ]] || { echo "scale_out.sh: needs root (network namespaces)" >&2; exit 2; }
ip netns list >/dev/null || { echo "scale_out.sh: needs ip netns (iproute2)" >&2; exit 2; }
if [[ -z "${SPRL_BIN_DIR:-}" ]]; then
  cargo build --release --quiet -p sprl-nodes --bins
  export SPRL_BIN_DIR="$root/target/release"
fi
work="$(mktemp -d)"
base="sprlb$$"
hub="$base-hub"
made=()
cleanup() {
  for ns in "${made[@]}"; do
    for pid in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$pid" 2>/dev/null || true; done
    ip netns del "$ns" 2>/dev/null || true
  done
  rm -rf "$work"
}
trap cleanup EXIT

max=0
for k in $ks; do [[ $k -gt $max ]] && max=$k; done
ip netns add "$hub"; made+=("$hub")
ip -n "$hub" link add br0 type bridge mcast_snooping 0
ip -n "$hub" link set br0 up
for ((h = 0; h <= max; h++)); do
  ns="$base-h$h"
  ip netns add "$ns"; made+=("$ns")
  ip -n "$hub" link add "p$h" type veth peer name eth0 netns "$ns"
  ip -n "$hub" link set "p$h" master br0 up
  ip -n "$ns" addr add "10.77.0.$((h + 1))/24" dev eth0
  ip -n "$ns" link set eth0 up
  ip -n "$ns" link set lo up
  ip -n "$ns" route add 224.0.0.0/4 dev eth0
done

cpu() { # pid -> "utime stime" in clock ticks, while it runs
  awk '{print $14, $15}' "/proc/$1/stat" 2>/dev/null || true
}
seconds() { # log file, needle -> epoch seconds of each matching line's timestamp
  grep -a "$2" "$1" | sed 's/\x1b\[[0-9;]*m//g' | awk '{print $1}' |
    while read -r t; do date -d "$t" +%s.%N; done
}
ticks="$(getconf CLK_TCK)"
per_iteration="$(awk '/episodes_per_iteration:/ {print $2; exit}' "launch_scripts/params/$setting.yaml")"
echo "scale_out.sh: $setting, $iterations updates of $per_iteration episodes, seed 1, domain $domain, $(nproc) cores"
reference=""
for k in $ks; do
  out="$work/run-$k"
  echo "== K=$k remote environment node(s); before: $(uptime)"
  export NO_COLOR=1 RUST_LOG="warn,sprl_nodes=info"
  ip netns exec "$base-h0" launch_scripts/graph.sh --setting "$setting" --remote-envs "$k" \
    --domain "$domain" --out "$out" -- -p "update.iterations:=$iterations" >"$work/learner-$k.log" 2>&1 &
  learner=$!
  workers=()
  for ((i = 0; i < k; i++)); do
    ip netns exec "$base-h$((i + 1))" launch_scripts/worker.sh --setting "$setting" \
      --first "$i" --envs 1 --workers "$k" --domain "$domain" --run-id "$setting-seed1" \
      --interface eth0 --peer 10.77.0.1 --log-dir "$work/worker-$k-$i" \
      -- -p "update.iterations:=$iterations" >"$work/worker-$k-$i.log" 2>&1 &
    workers+=("$!")
  done
  # The learner's node pids, from graph.sh's listing, then their CPU time until they exit.
  for _ in $(seq 1 100); do grep -q "curriculum pid" "$work/learner-$k.log" 2>/dev/null && break; sleep 0.1; done
  declare -A last=()
  pids=()
  for node in update policy curriculum; do
    pid="$(sed -n "s/.*  $node pid \([0-9]*\)/\1/p" "$work/learner-$k.log")"
    pids+=("$node:$pid")
  done
  while kill -0 "$learner" 2>/dev/null; do
    for entry in "${pids[@]}"; do
      t="$(cpu "${entry#*:}")"
      [[ -n "$t" ]] && last[${entry%%:*}]="$t"
    done
    sleep 0.1
  done
  status=0
  wait "$learner" || status=$?
  for w in "${workers[@]}"; do wait "$w" || status=$?; done
  if [[ $status -ne 0 ]]; then
    echo "scale_out.sh: K=$k failed (exit $status); logs:" >&2
    tail -n 20 "$work"/learner-"$k".log "$work"/worker-"$k"-*.log "$out"/logs/*.log >&2
    exit 1
  fi
  mapfile -t updated < <(seconds "$out/logs/update.log" "updated iteration=")
  n=${#updated[@]}
  [[ $n -eq $iterations ]] || { echo "scale_out.sh: $n updates logged, not $iterations" >&2; exit 1; }
  span="$(echo "${updated[$((n - 1))]} - ${updated[0]}" | bc -l)"
  line="K=$k: $(echo "($n - 1) * $per_iteration / $span" | bc -l | xargs printf '%.0f') episodes/s,"
  line="$line $(echo "$span / ($n - 1)" | bc -l | xargs printf '%.3f') s wall per iteration;"
  for node in update policy curriculum; do
    read -r u s <<<"${last[$node]:-0 0}"
    line="$line $node $(echo "($u + $s) / $ticks / $iterations" | bc -l | xargs printf '%.3f')"
  done
  echo "$line CPU s per iteration"
  served=""
  for ((i = 0; i < k; i++)); do
    served="$served $(grep -ao 'served=[0-9]*' "$work/worker-$k-$i/environment_$i.log" | head -1)"
  done
  echo "   served:$served"
  echo "   after: $(uptime)"
  if [[ -z "$reference" ]]; then
    reference="$out/metrics.csv"
  elif ! cmp -s "$reference" "$out/metrics.csv"; then
    echo "scale_out.sh: K=$k metrics differ from the first run's" >&2
    diff "$reference" "$out/metrics.csv" >&2 || true
    exit 1
  fi
  unset last
done
echo "scale_out.sh: metrics.csv identical across K = $ks"
