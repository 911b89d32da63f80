#!/usr/bin/env bash
# arm.sh [--goal any|gripper] [--episodes N] [--rtf X] [--no-lockstep] [--viz] [--respawn]
#
# The 3-DOF arm of seed 001 through DDS: starts sim (arm_enabled) and policy_executor in arm
# mode (task: arm), training the arm policy first if its file is missing
# (q_trainer train --task arm --goal G). The executor runs N episodes — each ends on a
# touch, a ground contact or the timeout, is reported on /executor/status and in its log
# ("episode 3/100: reached after 31 decisions ..."), then /sim/reset re-places the object —
# prints the accuracy (wins / episodes from the first, as the course project counts) and
# exits; the set stops with it. Ctrl-C or the death of a node stops all (common.sh); the exit
# status is non-zero if a node failed. Every node gets --params-file params/NODE.yaml and
# the sim also reads params/arm.yaml (arm_params_file). ROS_DOMAIN_ID is honoured;
# PIONEER_POLICY_DIR (default target/policies/) is where the arm
# policies are trained to and read from.
#
#   --goal         any: touch the object with any part; gripper: with the gripper only
#                  (default any)
#   --episodes N   episodes to run, 0 = until Ctrl-C (default 100)
#   --rtf X        sim real_time_factor, 0 = as fast as possible (default 0)
#   --no-lockstep  do not make the sim wait for the executor's answer to each
#                  /arm/joint_states (then use --rtf 1: at 0 the executor falls behind)
#   --viz          also start viz, the Foxglove WebSocket bridge (ws://127.0.0.1:8765)
#   --respawn      restart a node that dies (after 1 s) instead of stopping the set, as
#                  ROS 2 launch's respawn=True
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$PIONEER_ROOT"

goal=any episodes=100 rtf=0.0 lockstep=true viz=0
while (($#)); do
  case $1 in
    --goal|--episodes|--rtf)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --goal) goal=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --rtf) rtf=$2; shift 2 ;;
    --no-lockstep) lockstep=false; shift ;;
    --viz) viz=1; shift ;;
    --respawn) export PIONEER_RESPAWN=1; shift ;;
    -h|--help) sed -n '2,24p' "$0"; exit 0 ;;
    *) log "unknown argument $1 (see --help)"; exit 2 ;;
  esac
done
case $goal in any|gripper) ;; *) log "--goal must be any or gripper"; exit 2 ;; esac
[[ $episodes =~ ^[0-9]+$ ]] || { log "--episodes must be an integer >= 0"; exit 2; }

build_nodes
pdir=${PIONEER_POLICY_DIR:-$PIONEER_ROOT/target/policies}
mkdir -p "$pdir"
policy=$pdir/arm_$goal.policy
if [[ ! -f $policy ]]; then
  log "training $policy (q_trainer train --task arm --goal $goal)"
  "$PIONEER_BIN_DIR/q_trainer" train --task arm --goal "$goal" --out "$policy" >&2 || {
    log "training failed"
    exit 1
  }
fi

launch sim --ros-args -p arm_enabled:=true -p arm_params_file:=params/arm.yaml \
  -p arm_lockstep:=$lockstep -p real_time_factor:=$rtf
launch policy_executor --ros-args -p task:=arm -p "policy_files:=[$policy]" \
  -p arm_goal:=$goal -p arm_episodes:=$episodes -p arm_params_file:=params/arm.yaml
((viz)) && launch viz
log "arm set running: goal $goal, $episodes episodes, real_time_factor $rtf, lockstep $lockstep"
supervise
