#!/usr/bin/env bash
# demo.sh [--record DIR] [--rtf X] [--out DIR] [--viz] [--respawn] — README's main job.
#
# On a fresh machine: builds everything, trains the policies (q_trainer, seconds), then runs
# the report's three testing experiments through the full DDS node set (sim, sonar,
# odometry, velocity_controller, policy_executor as separate processes, on sim time):
#   1. task 1 (seed 002 §4.6.2, Figure 4.8): the report's four goals in the empty arena;
#   2. task 2 (§4.7.2): goals around the fixed obstacles of params/maps/task2_fixed.txt,
#      one policy per goal cell, as the report trains them;
#   3. task 3 (§4.8.2): goals on params/maps/demo_clutter.txt, a map the policy was never
#      trained on; the robot senses the obstacles with its sonar only.
# For each goal it prints reached or not, time, path length (vs the grid optimum) and
# collisions, and writes a trajectory PNG per experiment (map, obstacles, driven path from
# /ground_truth/odom, goals) and the JSON figures into --out (default target/demo).
# --rtf X: the sim's real-time factor, default 0: every node in lockstep on sim time as
# fast as the loop allows (executor_eval's set-up), so the printed table is the same on
# every run; --rtf 1 to watch it at real time.
# --record DIR records each experiment as a rosbag2 bag DIR/taskN (when the recorder is
# built). --viz also starts viz, the Foxglove WebSocket bridge (ws://127.0.0.1:8765), for
# each experiment. --respawn restarts a node that dies instead of stopping the set.
# ROS_DOMAIN_ID is honoured; Ctrl-C stops everything.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/common.sh"
cd "$PIONEER_ROOT"

record="" rtf=0 out=target/demo viz=()
while (($#)); do
  case $1 in
    --record|--rtf|--out)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --record) record=$2; shift 2 ;;
    --rtf) rtf=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --viz) viz=(--viz); shift ;;
    --respawn) export PIONEER_RESPAWN=1; shift ;;
    -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
    *) log "unknown argument $1 (see --help)"; exit 2 ;;
  esac
done
mkdir -p "$out"
build_nodes
export PIONEER_NO_BUILD=1

failed=0
# run NAME ARGS...: one experiment through navigate.sh.
run() {
  local name=$1
  shift
  local rec=()
  [[ -n $record ]] && rec=(--record "$record/$name")
  printf '\n=== %s ===\n' "$name"
  "$here/navigate.sh" "$@" --rtf "$rtf" "${rec[@]}" "${viz[@]}" \
    --plot "$out/$name.png" --json "$out/$name.json" | grep -v '^{' || failed=1
}

# Seed 002 §4.6.2, Figure 4.8: (0,0) → (1250,1250) → (−750,1250) → (−2250,750) → (250,−250) mm.
run task1 --task task1 --goals "1.25,1.25;-0.75,1.25;-2.25,0.75;0.25,-0.25"
# Task 2: cells (1,8), (8,1), (3,4) — the last one in the pocket of the upper obstacle — and
# the report's (5,5).
run task2 --task task2 --goal-cells "1,8 8,1 3,4 5,5" \
  --goals "1.75,1.75;-1.75,-1.75;-0.25,0.75;0.25,-0.25"
# Task 3 on a map it has never seen.
run task3 --task task3 --map params/maps/demo_clutter.txt \
  --goals "1.75,1.25;-1.25,-1.75;-1.75,1.75"

printf '\nplots: %s/task1.png %s/task2.png %s/task3.png\n' "$out" "$out" "$out"
exit $failed
