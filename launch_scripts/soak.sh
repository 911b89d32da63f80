#!/usr/bin/env bash
# soak.sh [--minutes 30] [--out target/soak] [--sample-s 5] [--warmup-s 120]
#
# The soak of issue 15 (a command, not CI): the node set (sim, sonar, odometry,
# velocity_controller, policy_executor) in lockstep at real_time_factor 0, through DDS, on
# params/maps/demo_clutter.txt with the task-3 options policy, driving one cycle of goals
# after another (a new goal_sender per cycle) for --minutes of wall time, with the recorder
# recording the reliable topics. Every --sample-s it samples VmRSS and the open file
# descriptors of every node from /proc (OUT/samples.csv). At the end it stops the set
# (SIGINT) and tests/peer/soak_check.py checks:
#   - no reliable sample lost: every /wheel_states stamp is one sim period after the last
#     (no gap), and /odom, /ground_truth/odom and /cmd_vel_stamped (each answers one
#     /wheel_states in lockstep) carry exactly the stamps /wheel_states carries;
#   - RSS and FDs of every node at the end against the first sample after --warmup-s
#     (issue 15: <= 5 % growth);
#   - no goal missed that the same goal on a fresh start reaches: cycle 1 is driven from a
#     fresh start (new node set), every later cycle is compared with it goal by goal.
# It prints one JSON report (also OUT/report.json) and exits 0 only if all three hold.
# Environment: ROS_DOMAIN_ID (run it in a network namespace of your own), PIONEER_BIN_DIR,
# PIONEER_NO_BUILD=1 (see common.sh); PIONEER_POLICY_DIR (default target/policies).
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$PIONEER_ROOT"

minutes=30 out=target/soak sample_s=5 warmup_s=120
while (($#)); do
  case $1 in
    --minutes|--out|--sample-s|--warmup-s)
      (($# >= 2)) || { log "$1 needs a value (see --help)"; exit 2; } ;;&
    --minutes) minutes=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --sample-s) sample_s=$2; shift 2 ;;
    --warmup-s) warmup_s=$2; shift 2 ;;
    -h|--help) sed -n '2,21p' "$0"; exit 0 ;;
    *) log "unknown argument $1 (see --help)"; exit 2 ;;
  esac
done
for v in "minutes:$minutes" "sample-s:$sample_s" "warmup-s:$warmup_s"; do
  [[ ${v#*:} =~ ^[0-9]+([.][0-9]+)?$ ]] || { log "--${v%%:*} ${v#*:}: expected a number >= 0"; exit 2; }
done
python=$PIONEER_ROOT/target/peer-venv/bin/python
[[ -x $python ]] || { log "no $python (run tests/peer/setup_venv.sh)"; exit 1; }
[[ -e $out ]] && { log "--out $out exists (remove it or choose another)"; exit 2; }
mkdir -p "$out"
# Every node's log (and the launcher's) goes to OUT/nodes.log; progress to the terminal.
exec 3>&2 >"$out/nodes.log" 2>&1
say() { printf '[soak] %s\n' "$*" >&3; }
say "logs in $out/nodes.log; $minutes min of goal cycles"

build_nodes
pdir=${PIONEER_POLICY_DIR:-$PIONEER_ROOT/target/policies}
policy=$pdir/task3_options.policy
if [[ ! -f $policy ]]; then
  mkdir -p "$pdir"
  log "training $policy"
  "$PIONEER_BIN_DIR/q_trainer" train --task task3 --grid 10 --out "$policy" >&2
fi
map=params/maps/demo_clutter.txt
# One cycle: the four corners, then back beside the start. All free cells of the map.
cycle="-2.25,2.25;2.25,2.25;2.25,-2.25;-2.25,-2.25;0.25,0.25"

# Lockstep as executor_eval starts it (nodes/policy_executor/src/bin/executor_eval.rs):
# the waits nest, executor (sonar 1 s, goal 30 s) < controller (40 s) < sim (50 s).
sim_time=(-p use_sim_time:=true)
launch sonar --ros-args "${sim_time[@]}"
launch odometry --ros-args "${sim_time[@]}"
launch velocity_controller --ros-args "${sim_time[@]}" -p control_trigger:=lockstep \
  -p cmd_wait_timeout_s:=40.0
launch policy_executor --ros-args "${sim_time[@]}" -p lockstep:=true \
  -p lockstep_goal_wait_s:=30.0 -p task:=task3 -p "policy_files:=[$policy]"
# The recorder's DDS cache keeps taken samples up to its limit: 5000 per topic (83 s of
# backlog at the soak's ~60 Hz) fills within the warm-up, so its RSS is flat after it.
launch recorder record -o "$out/bag" --cache-samples 5000 /wheel_states /odom \
  /ground_truth/odom /cmd_vel_stamped /motor_cmd /bumper /goal_pose /executor/status \
  --ros-args "${sim_time[@]}"
sleep 2 # the sim last, once every subscription can match (as executor_eval)
launch sim --ros-args -p map_file:="$map" -p real_time_factor:=0.0 -p lockstep:=true \
  -p lockstep_timeout_s:=50.0 -p lockstep_start_timeout_s:=120.0

# The nodes' pids, for the sampler (each pid is the node's own process: launch execs it).
: >"$out/pids"
for i in "${!PIONEER_PIDS[@]}"; do
  echo "${PIONEER_NAMES[$i]} ${PIONEER_PIDS[$i]}" >>"$out/pids"
done

sampler() {
  local t0=$SECONDS
  echo "t_s,node,pid,rss_kb,fds" >"$out/samples.csv"
  while :; do
    local name pid
    while read -r name pid; do
      [[ -r /proc/$pid/status ]] || continue
      local rss fds
      rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null) || continue
      fds=$(find "/proc/$pid/fd" -mindepth 1 -maxdepth 1 2>/dev/null | wc -l)
      [[ -n $rss ]] || continue # it ended meanwhile
      echo "$((SECONDS - t0)),$name,$pid,$rss,$fds" >>"$out/samples.csv"
    done <"$out/pids"
    sleep "$sample_s"
  done
}

# Cycles of goals until the wall time is up; one goal_sender (one JSON) per cycle.
goal_loop() {
  local end=$((SECONDS + ${minutes%.*} * 60)) n=1
  [[ $minutes == *.* ]] && end=$(awk -v s="$SECONDS" -v m="$minutes" 'BEGIN {printf "%d", s + m * 60}')
  while ((n == 1 || SECONDS < end)); do
    local f
    f=$(printf '%s/cycle_%03d.json' "$out" "$n")
    "$PIONEER_BIN_DIR/goal_sender" "--goals=$cycle" --map "$map" --json "$f" \
      --ros-args -p use_sim_time:=true >"$out/goal_sender_$n.log" 2>&1 || {
      say "cycle $n: goal_sender failed (see $out/goal_sender_$n.log)"
      return 1
    }
    say "cycle $n done ($((SECONDS / 60)) min)"
    n=$((n + 1))
  done
}

sampler &
sampler_pid=$!
goal_loop &
loop_pid=$!
status=0
supervise "$loop_pid" || status=$?
kill "$sampler_pid" 2>/dev/null || true
wait "$sampler_pid" 2>/dev/null || true
loop_status=0
wait "$loop_pid" || loop_status=$?
((status == 0)) || say "a node failed (status $status); see $out/nodes.log"
((loop_status == 0)) || say "the goal loop failed; see $out/goal_sender_*.log"
say "checking the bag, the samples and the goals (tests/peer/soak_check.py)"
check=0
"$python" tests/peer/soak_check.py "$out" "$warmup_s" >"$out/report.json" 2>&3 || check=$?
cat "$out/report.json" >&3
((status == 0 && loop_status == 0 && check == 0))
