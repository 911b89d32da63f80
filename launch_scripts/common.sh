# Shared by the launch scripts: start nodes with their params files, prefix each node's
# log lines with its name, and supervise them: Ctrl-C (SIGINT/SIGTERM) or the exit of any
# node stops all of them; the script exits non-zero if any node failed.
#
# Use:  source "$(dirname "$0")/common.sh"
#       launch sim [--ros-args extra...]     # starts target/release/sim with params/sim.yaml
#       supervise                            # returns when everything has stopped
# Environment: ROS_DOMAIN_ID is passed through untouched; PIONEER_BIN_DIR overrides where
# the binaries are (default target/release); PIONEER_NO_BUILD=1 skips the build step;
# PIONEER_RESPAWN=1 (the scripts' --respawn) restarts a node that dies, as ROS 2 launch's
# `respawn=True` does, after PIONEER_RESPAWN_DELAY_S (default 1 s), instead of stopping the
# set; a node that exits with status 2 (refused its configuration) is not restarted.

PIONEER_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PIONEER_BIN_DIR=${PIONEER_BIN_DIR:-$PIONEER_ROOT/target/release}
declare -a PIONEER_PIDS=()
declare -a PIONEER_NAMES=()
declare -a PIONEER_ARGS=()
declare -A PIONEER_REAPED=() # pid -> exit status, for nodes already waited for
PIONEER_STOPPING=0
PIONEER_FAILED=0

log() { printf '[launch] %s\n' "$*" >&2; }

# Lockstep on sim time (real_time_factor 0, as executor_eval runs it): the `-p` arguments
# NODE needs on top of use_sim_time. The sim waits each control period for the controller's
# answer and holds its first period (sent again every 0.2 s) until the chain has answered,
# so the run does not depend on which node joins last; the controller answers each /odom on
# the executor's /cmd_vel_stamped; the executor decides at each /odom stamp. The waits nest
# (executor 30 s < controller 40 s < sim 50 s): nobody gives up on a node that only waits
# for another. Use: `mapfile -t a < <(lockstep_args sim)`.
lockstep_args() {
  case $1 in
    sim) printf '%s
' -p lockstep:=true -p lockstep_timeout_s:=50.0 -p lockstep_start_timeout_s:=120.0 ;;
    velocity_controller) printf '%s
' -p control_trigger:=lockstep -p cmd_wait_timeout_s:=40.0 ;;
    policy_executor) printf '%s
' -p lockstep:=true -p lockstep_goal_wait_s:=30.0 ;;
  esac
}

# Builds the release binaries once (cargo is a no-op when they are up to date).
build_nodes() {
  if [[ ${PIONEER_NO_BUILD:-0} != 1 ]]; then
    log "building the nodes (cargo build --release)"
    (cd "$PIONEER_ROOT" && cargo build --release --workspace --bins --quiet) || {
      log "build failed"
      exit 1
    }
  fi
}

# launch NAME [ARGS...]: starts NAME with `--ros-args --params-file params/NAME.yaml`
# (when that file exists) followed by ARGS (which may add `-p k:=v`, remaps, ...).
# ARGS before a literal `--ros-args` are the node's own arguments.
launch() {
  local name=$1
  shift
  local bin=$PIONEER_BIN_DIR/$name
  [[ -x $bin ]] || {
    log "no binary $bin (build with: cargo build --release)"
    exit 1
  }
  PIONEER_NAMES+=("$name")
  PIONEER_ARGS+=("$(printf '%q ' "$@")")
  PIONEER_PIDS+=(0)
  start_node $((${#PIONEER_NAMES[@]} - 1))
}

# start_node INDEX: (re)starts node INDEX of PIONEER_NAMES with its saved arguments.
start_node() {
  local i=$1
  local name=${PIONEER_NAMES[$i]}
  local -a saved
  eval "saved=(${PIONEER_ARGS[$i]})"
  local own=() ros=()
  local in_ros=0
  for a in "${saved[@]}"; do
    if [[ $a == --ros-args ]]; then in_ros=1; continue; fi
    if ((in_ros)); then ros+=("$a"); else own+=("$a"); fi
  done
  local params=()
  [[ -f $PIONEER_ROOT/params/$name.yaml ]] && params=(--params-file "$PIONEER_ROOT/params/$name.yaml")
  "$PIONEER_BIN_DIR/$name" "${own[@]}" --ros-args "${params[@]}" "${ros[@]}" \
    > >(sed -u "s/^/[$name] /") 2> >(sed -u "s/^/[$name] /" >&2) &
  PIONEER_PIDS[$i]=$!
  log "started $name (pid $!)"
}

# Stops every node still running: SIGINT, then SIGKILL after 5 s.
stop_all() {
  PIONEER_STOPPING=1
  local pid
  for pid in "${PIONEER_PIDS[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  local deadline=$((SECONDS + 5))
  while ((SECONDS < deadline)); do
    local alive=0
    for pid in "${PIONEER_PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    ((alive)) || break
    sleep 0.1
  done
  for pid in "${PIONEER_PIDS[@]}"; do
    if kill -0 "$pid" 2>/dev/null; then
      log "killing pid $pid (did not stop on SIGINT)"
      kill -KILL "$pid" 2>/dev/null || true
      PIONEER_FAILED=1
    fi
  done
}

# Collects exit statuses; a node that exits non-zero (other than by our SIGINT) fails the set.
reap() {
  local i status
  for i in "${!PIONEER_PIDS[@]}"; do
    local pid=${PIONEER_PIDS[$i]}
    if [[ -n ${PIONEER_REAPED[$pid]:-} ]]; then
      status=${PIONEER_REAPED[$pid]}
    elif wait "$pid" 2>/dev/null; then status=0; else status=$?; fi
    if ((status != 0)); then
      log "${PIONEER_NAMES[$i]} exited with status $status"
      PIONEER_FAILED=1
    fi
  done
}

on_signal() {
  log "stopping all nodes"
  stop_all
}

# supervise [WATCH_PID]: waits until a node exits, a signal arrives, or WATCH_PID (e.g. a
# goal-sending client) exits; then stops everything. Returns 0 only if no node failed.
supervise() {
  local watch=${1:-}
  trap on_signal INT TERM
  while ((!PIONEER_STOPPING)); do
    local i
    for i in "${!PIONEER_PIDS[@]}"; do
      if ! kill -0 "${PIONEER_PIDS[$i]}" 2>/dev/null; then
        local status=0
        wait "${PIONEER_PIDS[$i]}" 2>/dev/null || status=$?
        PIONEER_REAPED[${PIONEER_PIDS[$i]}]=$status
        if [[ ${PIONEER_RESPAWN:-0} == 1 ]] && ((status != 2)) && ((!PIONEER_STOPPING)); then
          log "${PIONEER_NAMES[$i]} exited with status $status; respawning it in ${PIONEER_RESPAWN_DELAY_S:-1} s"
          sleep "${PIONEER_RESPAWN_DELAY_S:-1}"
          ((PIONEER_STOPPING)) || start_node "$i"
          continue
        fi
        log "${PIONEER_NAMES[$i]} exited with status $status; stopping the others"
        stop_all
        break
      fi
    done
    if [[ -n $watch ]] && ! kill -0 "$watch" 2>/dev/null; then
      stop_all
      break
    fi
    sleep 0.2
  done
  trap - INT TERM
  reap
  return $PIONEER_FAILED
}
