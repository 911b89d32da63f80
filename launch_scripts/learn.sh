#!/usr/bin/env bash
# learn.sh --task task1|task2 [--episodes N] [--seed S] [--init FILE] [--grid N] [--map FILE]
#          [--goal-cell M,N]
#          [--rtf X] [--planning N] [--episode-log CSV] --out FILE
# learn.sh --task arm [--goal any|gripper] [--episodes N] [--seed S] [--init FILE] [--rtf X]
#          [--episode-log CSV] --out FILE
# learn.sh --task task3 [--episodes N] [--seed S] [--init FILE] [--rtf X] [--episode-log CSV]
#          --out FILE
#
# Online learning (issue 14): starts sim, sonar, odometry and velocity_controller in
# lockstep at real_time_factor 0 (as fast as the loop runs; the trainer answers each period
# on /cmd_vel_stamped, as policy_executor does), then `q_trainer train --online`, which
# learns by driving the simulated P3-DX through DDS with the executor's motion layer on the
# executor's fused pose (episodes start with /sim/set_pose + /odometry/set_pose
# in a random free cell) and writes the same policy file as the offline trainer, which
# policy_executor (navigate.sh) runs unchanged. The set stops when the trainer is done;
# Ctrl-C or the death of any node stops all of them (common.sh); the exit status is
# non-zero if one failed. Every node gets --params-file params/NODE.yaml; ROS_DOMAIN_ID is
# honoured. With --task arm: sim (arm_enabled, arm_lockstep, params/arm.yaml) and
# `q_trainer train --task arm --online`, which learns through /arm/joint_states,
# /arm/target, /arm/contact and /arm/joint_velocity_cmd, episode by episode as
# policy_executor's arm mode (arm.sh) runs them, /sim/reset re-placing the object. With
# --task task3: sim, sonar, odometry and velocity_controller in lockstep as navigate.sh runs
# them, and `q_trainer train --task task3 --online`, which drives policy_executor's own
# lockstep loop with the options policy it learns (ε-greedy sides at hit points), each
# episode on a random 10x10 map (20 % occupied) that /sim/set_pose puts into the sim.
#
#   --task      task1: empty arena of --grid N cells (default 10); task2: --map (default
#               params/maps/task2_fixed.txt, goal cell 5,5 or --goal-cell); arm: the
#               3-DOF arm of seed 001; task3: the options policy (seed 002 §5.2.2) on
#               random maps.
#   --goal      arm: any (any part touching the object wins, default) or gripper
#   --episodes  episodes to run; without it tasks 1-2 stop when the greedy policy reaches
#               the goal from every start, the arm runs its 30 000 and task3 100
#   --init      start from this (model-trained) policy and fine-tune it online
#   --rtf X     sim real_time_factor (default 0)
#   --planning  Dyna-Q planning updates after each move, on a model of the arena learnt
#               from the moves (default 0: the report's learning from the moves alone)
#   --episode-log CSV
#               a row per episode (episode, wall_s, return, success_last100), for
#               `q_trainer curves` (a learning curve against wall time)
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$PIONEER_ROOT"

task="" episodes="" seed="" init="" out="" grid="" map="" rtf=0.0 episode_log="" planning="" goal_cell="" goal=""
while (($#)); do
  case $1 in
    --task|--episodes|--seed|--init|--out|--grid|--map|--goal-cell|--goal|--rtf|--planning|--episode-log)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --task) task=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --init) init=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --grid) grid=$2; shift 2 ;;
    --map) map=$2; shift 2 ;;
    --goal-cell) goal_cell=$2; shift 2 ;;
    --goal) goal=$2; shift 2 ;;
    --rtf) rtf=$2; shift 2 ;;
    --planning) planning=$2; shift 2 ;;
    --episode-log) episode_log=$2; shift 2 ;;
    -h|--help) sed -n '2,/^[^#]/{/^#/p}' "$0"; exit 0 ;;
    *) log "unknown argument $1 (see --help)"; exit 2 ;;
  esac
done
[[ -n $out ]] || { log "--out FILE is required"; exit 2; }
case $task in
  task1|task2|task3|arm) ;;
  *) log "--task must be task1, task2, task3 or arm (got '${task}')"; exit 2 ;;
esac
if [[ $task == arm ]]; then
  case ${goal:-any} in any|gripper) ;; *) log "--goal must be any or gripper (got '$goal')"; exit 2 ;; esac
  [[ -z $planning || $planning == 0 ]] || { log "--planning is for task1 and task2 (the arm's state is continuous)"; exit 2; }
  [[ -z $grid && -z $map && -z $goal_cell ]] || { log "--grid, --map and --goal-cell are for task1 and task2"; exit 2; }
else
  [[ -z $goal ]] || { log "--goal is for --task arm (task 2 takes --goal-cell)"; exit 2; }
fi
if [[ $task == task3 ]]; then
  [[ -z $planning || $planning == 0 ]] || { log "--planning is for task1 and task2"; exit 2; }
  [[ -z $grid && -z $map && -z $goal_cell ]] || { log "--grid, --map and --goal-cell are for task1 and task2 (task3 draws its maps)"; exit 2; }
fi
[[ -z $episodes || $episodes =~ ^[1-9][0-9]*$ ]] || { log "--episodes must be an integer >= 1"; exit 2; }
[[ -z $seed || $seed =~ ^[0-9]+$ ]] || { log "--seed must be an integer >= 0"; exit 2; }
[[ -z $planning || ( $planning =~ ^[0-9]{1,7}$ && 10#$planning -le 1000000 ) ]] ||
  { log "--planning must be an integer from 0 to 1000000 (got '$planning')"; exit 2; }
[[ -z $goal_cell || $task != task1 ]] || { log "--goal-cell is for task2 (task 1 draws a goal per episode)"; exit 2; }
[[ -z $grid || $grid =~ ^([2-9]|[1-9][0-9]+)$ ]] || { log "--grid must be an integer >= 2"; exit 2; }
grid=${grid:-10}
[[ -z $init || -f $init ]] || { log "--init $init: no such file"; exit 2; }

build_nodes

trainer=(train --task "$task" --online --out "$out")
[[ -n $episodes ]] && trainer+=(--episodes "$episodes")
[[ -n $seed ]] && trainer+=(--seed "$seed")
[[ -n $init ]] && trainer+=(--init "$init")
[[ -n $episode_log ]] && trainer+=(--episode-log "$episode_log")

if [[ $task == arm ]]; then
  launch sim --ros-args -p arm_enabled:=true -p arm_params_file:=params/arm.yaml \
    -p arm_lockstep:=true -p real_time_factor:="$rtf"
  launch q_trainer "${trainer[@]}" --goal "${goal:-any}" --ros-args
  log "learning the arm online (real_time_factor $rtf, arm lockstep); the set stops when q_trainer is done"
  supervise
  exit
fi

if [[ $task == task3 ]]; then
  mapfile -t ls_sim < <(lockstep_args sim)
  mapfile -t ls_ctrl < <(lockstep_args velocity_controller)
  sim_time=(-p use_sim_time:=true)
  # The sim starts in an empty arena of the maps' size; each episode sends its own map.
  launch sim --ros-args -p arena_rows:=10 -p arena_cols:=10 -p real_time_factor:="$rtf" "${ls_sim[@]}"
  launch sonar --ros-args "${sim_time[@]}"
  launch odometry --ros-args "${sim_time[@]}"
  launch velocity_controller --ros-args "${sim_time[@]}" "${ls_ctrl[@]}"
  launch q_trainer "${trainer[@]}" --state options --grid 10 --ros-args "${sim_time[@]}"
  log "learning task3 (options) online (real_time_factor $rtf, lockstep); the set stops when q_trainer is done"
  supervise
  exit
fi

# The same disc as navigate.sh drives with (0.2 m; the P3-DX is 381 mm wide), so the
# contacts learnt are the ones the executor meets.
mapfile -t ls_sim < <(lockstep_args sim)
mapfile -t ls_ctrl < <(lockstep_args velocity_controller)
sim_args=(-p robot_radius_m:=0.2 -p real_time_factor:="$rtf" "${ls_sim[@]}")
if [[ $task == task1 ]]; then
  sim_args+=(-p arena_rows:="$grid" -p arena_cols:="$grid")
  trainer+=(--grid "$grid")
else
  map=${map:-params/maps/task2_fixed.txt}
  sim_args+=(-p map_file:="$map")
  trainer+=(--map "$map")
  [[ -n $goal_cell ]] && trainer+=(--goal-cell "$goal_cell")
fi
[[ -n $planning ]] && trainer+=(--planning "$planning")
sim_time=(-p use_sim_time:=true)

launch sim --ros-args "${sim_args[@]}"
launch sonar --ros-args "${sim_time[@]}"
launch odometry --ros-args "${sim_time[@]}"
launch velocity_controller --ros-args "${sim_time[@]}" "${ls_ctrl[@]}"
launch q_trainer "${trainer[@]}" --ros-args "${sim_time[@]}"
log "learning $task online (real_time_factor $rtf, lockstep); the set stops when q_trainer is done"
supervise
