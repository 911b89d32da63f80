#!/usr/bin/env bash
# navigate.sh [--task task1|task2|task3] [--map FILE] [--record DIR] [--goal-cells "M,N M,N"]
#             [--rtf X] [--viz] [--respawn] [--goals "x,y;x,y" [--plot PNG] [--json FILE]]
#
# Starts sim, sonar, odometry, velocity_controller and policy_executor (training the policy
# first if its file is missing) and drives to each goal sent on /goal_pose (RViz "2D Goal
# Pose", `ros2 topic pub`, or --goals, which runs our goal_sender client and stops the set
# when it is done). Every node gets --params-file params/NODE.yaml; all but sim run on sim
# time. Ctrl-C or the death of any node stops all of them (common.sh); the exit status is
# non-zero if a node (or the client) failed. ROS_DOMAIN_ID is honoured; PIONEER_POLICY_DIR
# (default target/policies/) is where policies are trained to and read from.
#
#   --task       task1: empty arena, policy on the relative cell (seed 002 §4.6)
#                task2: fixed map, one policy per goal cell (§4.7); goals need --goal-cells
#                task3: any map, sonar (§4.8; options policy of §5.2.2) — the default
#   --map        map the sim runs (map_server YAML or ASCII); task 2 default
#                params/maps/task2_fixed.txt (the executor knows it), task 3 default
#                params/maps/demo_clutter.txt (the executor does not know it: sonar only)
#   --goal-cells task 2: cells "M,N" to train policies for (default "5,5", the report's)
#   --record DIR records every topic with the recorder, if it is built
#   --rtf X      sim real-time factor (default 1); 0 = lockstep on sim time, as fast as the
#                loop allows, the same run every time (executor_eval's set-up, common.sh)
#   --lockstep   lockstep at an rtf above 0 too
#   --viz        also start viz, the Foxglove WebSocket bridge (ws://127.0.0.1:8765, see
#                params/viz.yaml), drawing the policy's greedy actions
#   --respawn    restart a node that dies (after 1 s) instead of stopping the set, as ROS 2
#                launch's respawn=True; the executor holds the drive while /odom is missing
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$PIONEER_ROOT"

task=task3 map="" record="" goal_cells="5,5" rtf=1.0 goals="" plot="" json="" viz=0 lockstep=0
while (($#)); do
  case $1 in
    --task|--map|--record|--goal-cells|--rtf|--goals|--plot|--json)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --task) task=$2; shift 2 ;;
    --map) map=$2; shift 2 ;;
    --record) record=$2; shift 2 ;;
    --goal-cells) goal_cells=$2; shift 2 ;;
    --rtf) rtf=$2; shift 2 ;;
    --viz) viz=1; shift ;;
    --lockstep) lockstep=1; shift ;;
    --respawn) export PIONEER_RESPAWN=1; shift ;;
    --goals) goals=$2; shift 2 ;;
    --plot) plot=$2; shift 2 ;;
    --json) json=$2; shift 2 ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) log "unknown argument $1 (see --help)"; exit 2 ;;
  esac
done

build_nodes
# Policies are trained into (and read from) PIONEER_POLICY_DIR, default target/policies/.
pdir=${PIONEER_POLICY_DIR:-$PIONEER_ROOT/target/policies}
mkdir -p "$pdir"
trainer=$PIONEER_BIN_DIR/q_trainer

# train_if_missing FILE ARGS...: q_trainer train ARGS --out FILE, once.
train_if_missing() {
  local file=$1
  shift
  if [[ ! -f $file ]]; then
    log "training $file (q_trainer train $*)"
    "$trainer" train "$@" --out "$file" >&2 || { log "training failed"; exit 1; }
  fi
}

policies=() exec_map=""
case $task in
  task1)
    train_if_missing "$pdir/task1.policy" --task task1 --grid 10
    policies=("$pdir/task1.policy")
    ;;
  task2)
    map=${map:-params/maps/task2_fixed.txt}
    exec_map=$map
    stem=$(basename "${map%.*}")
    for c in $goal_cells; do
      f="$pdir/task2_${stem}_${c/,/_}.policy"
      train_if_missing "$f" --task task2 --map "$map" --goal-cell "$c"
      policies+=("$f")
    done
    ;;
  task3)
    map=${map:-params/maps/demo_clutter.txt}
    train_if_missing "$pdir/task3_options.policy" --task task3 --grid 10
    policies=("$pdir/task3_options.policy")
    ;;
  *) log "--task must be task1, task2 or task3"; exit 2 ;;
esac
policy_list=$(IFS=,; echo "[${policies[*]}]")

# The robot's disc radius is params/sim.yaml's robot_radius_m (0.2 m; why there), the one
# value every run uses.
sim_args=(-p real_time_factor:="$rtf")
[[ -n $map ]] && sim_args+=(-p map_file:="$map")
sim_time=(-p use_sim_time:=true)
# rtf 0: lockstep (as executor_eval); any start order gives the same run.
[[ $rtf =~ ^0*\.?0*$ ]] && lockstep=1
ls_sim=() ls_ctrl=() ls_exec=()
if ((lockstep)); then
  mapfile -t ls_sim < <(lockstep_args sim)
  mapfile -t ls_ctrl < <(lockstep_args velocity_controller)
  mapfile -t ls_exec < <(lockstep_args policy_executor)
fi

launch sim --ros-args "${sim_args[@]}" "${ls_sim[@]}"
launch sonar --ros-args "${sim_time[@]}"
launch odometry --ros-args "${sim_time[@]}"
launch velocity_controller --ros-args "${sim_time[@]}" "${ls_ctrl[@]}"
launch policy_executor --ros-args "${sim_time[@]}" "${ls_exec[@]}" -p task:="$task" \
  -p policy_files:="$policy_list" -p map_file:="$exec_map"
((viz)) && launch viz --ros-args "${sim_time[@]}" -p policy_file:="${policies[0]}"
if [[ -n $record ]]; then
  if [[ -x $PIONEER_BIN_DIR/recorder ]]; then
    launch recorder record -o "$record" -a --ros-args "${sim_time[@]}"
  else
    log "no recorder binary: --record $record ignored"
  fi
fi

if [[ -z $goals ]]; then
  log "ready: send goals on /goal_pose (geometry_msgs/PoseStamped, frame map); Ctrl-C stops"
  supervise
  exit $?
fi

client=("--goals=$goals")
[[ -n $map ]] && client+=(--map "$map")
[[ -n $plot ]] && client+=(--plot "$plot")
[[ -n $json ]] && client+=(--json "$json")
"$PIONEER_BIN_DIR/goal_sender" "${client[@]}" --ros-args -p use_sim_time:=true \
  2> >(sed -u "s/^/[goal_sender] /" >&2) &
client_pid=$!
status=0
supervise "$client_pid" || status=$?
# A node died first: the client would wait for its timeouts.
kill -INT "$client_pid" 2>/dev/null || true
client_status=0
wait "$client_pid" || client_status=$?
if ((client_status != 0)); then
  log "goal_sender exited with status $client_status"
  exit 1
fi
exit $status
