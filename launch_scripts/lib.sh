# Shared by graph.sh and worker.sh (sourced, not run). The caller sets `here`, `root`, `me`
# (its name for messages) and, before `stop_all`, the array `pids`.

# resolve_setting NAME_OR_FILE: sets `params` (absolute path of the parameter file) and
# `name` (the setting's name); exits 2 if the file does not exist.
resolve_setting() {
  if [[ -f "$1" ]]; then
    params="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"
    name="$(basename "$1" .yaml)"
  else
    params="$here/params/$1.yaml"
    name="$1"
  fi
  [[ -f "$params" ]] || { echo "$me: no parameter file $params" >&2; exit 2; }
}

# find_bins BINARY...: sets `bin` to $SPRL_BIN_DIR, else the first of target/release and
# target/debug holding every BINARY, else builds the release node binaries.
find_bins() {
  bin="${SPRL_BIN_DIR:-}"
  [[ -n "$bin" ]] && return
  local candidate b ok
  for candidate in "$root/target/release" "$root/target/debug"; do
    ok=1
    for b in "$@"; do [[ -x "$candidate/$b" ]] || ok=0; done
    if [[ $ok -eq 1 ]]; then bin="$candidate"; return; fi
  done
  echo "$me: building the node binaries (cargo build --release -p sprl-nodes --bins)"
  (cd "$root" && cargo build --release -q -p sprl-nodes --bins)
  bin="$root/target/release"
}

# stop_all: SIGTERM to every pid of `pids`, up to 5 s for them to end, then SIGKILL; once.
stopping=0
stop_all() {
  [[ $stopping -eq 1 ]] && return
  stopping=1
  local pid alive
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for _ in $(seq 1 50); do
    alive=0
    for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [[ $alive -eq 0 ]] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
