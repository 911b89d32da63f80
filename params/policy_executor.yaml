# policy_executor (seed 002 §4.6.2, §4.7.2, §4.8.2 testing stage; §3.3.1 motion controller):
# /goal_pose + /odom + /sonar/range_NN + /bumper -> /cmd_vel, /executor/status, /executor/path.
# Every key is optional (these are the defaults); an unknown key or an out-of-range value
# stops the node at start with the key, the file and what was expected.
# Read at start only: every key is read-only at run time (a ros2 param set is refused).
policy_executor:
  ros__parameters:
    # --- the policy ---
    policy_files: [target/policies/task3_options.policy]  # [paths] written by `q_trainer train`. Task 2: one file per goal cell, the one
                                    #   trained for the requested goal is used. Missing or corrupt: every goal fails with the reason.
    task: ""                        # task1 | task2 | task3 (report state or options) | "" = any. A policy of another task is refused.
                                    #   arm: arm mode (the arm policy policy_files[0] against the sim's arm; keys arm_* below).
    grid_rows: 10                   # [cells] arena rows; the policy's grid must match or it is refused ("grid 12x12, expected 10x10").
    grid_cols: 10                   # [cells] arena columns.
    cell_size_m: 0.5                # [m] cell size (seed: 0.5 m); must match the policy's and the sim's or cells are misplaced.
    map_file: ""                    # [path] known map (map_server YAML or ASCII) for goal checks; task 2: must be the policy's map.
                                    #   "" = empty arena: a goal in an obstacle is then only noticed by the sonar on the way.
    # --- sonar (seed 002 §4.8.2) ---
    obstacle_range_m: 0.55          # [m] an echo nearer than this to the robot centre sets its zone O_N/O_W/O_E/O_S (report task 3).
                                    #   Too small: the robot sees an obstacle only once it touches it; too large: far ones block moves.
    zone_mode: nearest              # nearest (the report: only the nearest obstacle sets a zone) | all (every echo within range).
    mapping_range_m: 1.2            # [m] echoes beyond this only clear the sensed map (log-odds grid, beam model in occupancy.rs)
                                    #   (the 30 deg cone is 0.6 m wide at 1.2 m). Too large: obstacles smeared over free cells.
    # --- localisation (our addition: the report relied on negligible wheel slip, §4.6.2) ---
    localiser_gain: 0.1             # [-] in [0, 1], 0 = odometry only. Per ring scan (25 Hz) this fraction of the offset that best
                                    #   fits the 16 ranges to the map is applied. High: sonar noise shakes the pose; off: slip drifts into walls.
    localiser_max_range_m: 3.0      # [m] longest reading matched, in [0.1, 5]. Short: open floor has nothing to match, slip drifts (1.2: 4-32 cm at 3 %).
    localiser_max_residual_m: 0.08  # [m] readings farther than this from the map's prediction are left out (an obstacle not
                                    #   mapped yet), in [0, 0.25]. Large: unmapped obstacles pull the pose; small: drift is not caught.
    localiser_range_delay_s: 0.04   # [s] how much older a Range's value is than its stamp (sonar.yaml's median of 3 at 25 Hz: 0.04), in [0, 1].
                                    #   Each reading is matched at the pose of its stamp less this. Wrong: the pose is pulled along the drive.
    # --- recovery (like Nav2's recovery behaviours) ---
    backoff_distance_m: 0.12        # [m] after a /bumper contact reverse this far, in [0, 0.5], then settle and re-plan.
    backoff_speed_mps: 0.1          # [m/s] reversing speed, in [0.01, 0.5].
    settle_s: 0.6                   # [s] stand still after backing off so the sonar refreshes map and pose, in [0, 10].
    recovery_limit: 4               # [contacts] recovered from per goal, in [0, 100]; one more fails the goal (0 = fail at once).
    relook_s: 1.0                   # [s] a goal cell the sensed map says is occupied is forgotten, faced and sensed again this
                                    #   long before it is refused, in [0, 10].
    look_s: 0.3                     # [s] options task: at a cell centre with a neighbour the sonar has not seen yet, stand still
                                    #   this long (once per cell) before deciding, in [0, 10]. 0: decide on what is known.
    # --- failures ---
    step_limit: 200                 # [cells] most moves per goal, then "failed: step limit". Too small: far goals fail.
    goal_timeout_s: 0.0             # [s sim] longest time per goal, then "failed: timeout: ..."; 0 = none. Checked on /odom: deterministic in lockstep.
    odom_timeout_s: 1.0             # [s sim] no /odom this long (and 0.5 s wall) while driving: robot stopped, "waiting: lost odometry ...",
                                    #     the drive goes on when /odom comes back (a cut link, a restarted node).
    odom_timeout_wall_s: 3.0        # [s wall] the same on the wall clock: a killed sim stops /clock, and sim time with it.
    odom_give_up_wall_s: 15.0       # [s wall] no /odom this long while driving: "failed: lost odometry". >= odom_timeout_wall_s;
                                    #     too short fails a goal over a brief outage, too long keeps a user waiting on a dead node.
    # --- motion controller (seed 002 §3.3.1: turn_to, then move_to_next) ---
    max_linear_mps: 0.35            # [m/s] top forward speed, in [0.01, 1.2]. Faster: more overshoot at the cell centres.
    max_angular_radps: 1.5          # [rad/s] top turn rate, in [0.05, 5].
    heading_gain_per_s: 3.0         # [1/s] w_d = gain * heading error, > 0. High: oscillates around the heading; low: slow turns.
    heading_tolerance_rad: 0.03     # [rad] turn_to is done inside this error, in [0.001, 0.5]. Large: the robot drives off the line.
    position_tolerance_m: 0.03      # [m] move_to_next is done inside this distance, in [0.001, 0.2].
    deceleration_mps2: 0.4          # [m/s^2] braking before a centre where the robot turns, > 0; keep below the
                                    #   velocity_controller's 1.5 m/s^2 ramp or the robot overshoots the centre.
    slow_clearance_m: 0.0           # [m] in [0, 5], 0 = off. Slow down by clearance: with less free space ahead than this (nearest range of
                                    #   the four front sonars, +-30 deg) move_to_next's top speed is max_linear_mps * clearance / this, at
                                    #   least 40 % of it. Large: slow near every wall; off: full speed up to the braking point.
    map_frame_id: map               # frame of goals and /executor/path (goals in `odom` are accepted: identical at start).
    frame_prefix: ""                # put before every frame id published and expected of goals (robot1/ -> goals in robot1/map), no leading /. Wrong: goals refused. Read at start.
    # --- lockstep on sim time (executor_eval; nodes/policy_executor/src/lockstep.rs) ---
    lockstep: false                 # [-] true: decide only on each /odom (stamp t) with exactly the sonar ranges stamped <= t (waiting for the
                                    #   latest firing), the bumper and goals taken at decision instants, the 50 ms check on sim time, and answer
                                    #   each /odom on /cmd_vel_stamped stamped t; needs velocity_controller control_trigger: lockstep. Same seed,
                                    #   same run on a busy or idle machine. Off: decisions follow DDS arrival order (fine at rtf > 0 for watching).
    lockstep_sonar_rate_hz: 25.0    # [Hz sim] in [0.1, 1000]; must equal the sim's sonar_rate_hz, or decisions wait for firings that never come.
    lockstep_sonar_wait_s: 1.0      # [s wall] > 0; longest wait for a firing's 16 ranges, then decide without them (one warning; no sonar node).
                                    #   Until one firing was complete (start-up: the sonar path still matching) lockstep_goal_wait_s instead.
    lockstep_goal_wait_s: 5.0       # [s wall] > 0; idle: longest wait at a decision for the next goal (sim time stands still), once per idle
                                    #   streak; also the first decision's wait for its /bumper and the first firing's for its ranges.
                                    #   Must stay below velocity_controller's cmd_wait_timeout_s. Too short: goal_sender's goals land late.
    # --- arm mode (task: arm; seed 001): the arm policy of policy_files[0] against the sim's arm ---
    arm_goal: ""                    # any | gripper | "" = whichever the policy was trained for. A policy of another goal is refused.
    arm_episodes: 100               # [episodes] run this many (each reported on /executor/status), then exit 0 with the accuracy;
                                    #   0 = until Ctrl-C. Each starts with /sim/reset (object re-placed from the sim's object_seed).
    arm_params_file: params/arm.yaml  # [path] the arm the sim simulates (sim's arm_params_file); "" = built-in defaults. A policy
                                    #   trained on another arm (geometry, limits, object size) is refused with the keys that differ.
