# The simulated Pioneer 3-DX (seed 002, chapter 3): dynamics eq. 3.17-3.18 driven by
# /motor_cmd [e_am, e_ad], unicycle kinematics eq. 3.8-3.10, wheel encoders, the 16-sonar
# ring, disc collisions (/bumper), /clock, /ground_truth/odom, /sim/reset.
# Voltage convention: e_am = (e_r + e_l)/2 (mean), e_ad = e_r - e_l (differential, + = CCW).
# Every key is optional (these are the defaults); an unknown key or an out-of-range value
# stops the node at start with the key, the file and the expected range.
# At run time only real_time_factor can be set (ros2 param set); every other key is
# read-only (the world is built at start) and a set of it is refused with the reason.
sim:
  ros__parameters:
    # --- time ---
    physics_rate_hz: 1000.0         # [Hz] fixed physics step, in [100, 100000]. Too low: motor dynamics (0.2 s) integrated coarsely, collisions late.
    real_time_factor: 1.0           # [x] sim s per wall s, >= 0; 0 = as fast as possible. Nodes without use_sim_time see wrong time if != 1.
    lockstep: false                 # [-] true: after each /wheel_states the sim waits for the /motor_cmd that answers it (the controller
                                    #     answers each /odom with one) before stepping on, so at real_time_factor 0 the DDS loop stays closed and
                                    #     the run is as deterministic as the in-process loop. Off at rtf 0: the controller falls behind, the loop opens.
    lockstep_timeout_s: 0.5         # [s wall] longest wait for that answer, > 0; then one warning and the sim steps on (no controller yet, or it died).
    lockstep_start_timeout_s: 0.0   # [s wall] >= 0, 0 = no hold. With lockstep: until the first /motor_cmd ever, hold sim time at the first control
                                    #     period (its topics sent again every 0.2 s) up to this long, so a run starts at the same sim time whichever
                                    #     node joins last (executor_eval). Too short: a slow start makes the run depend on start-up order.
    lockstep_delay_periods: 0       # [periods] in [0, 4]. 0 = strict: control period k+1 runs on the answer to /wheel_states k. 1 = on the answer to
                                    #     k-1: a 10 ms actuation delay (as a real bus has) that lets two loop round trips overlap, ~2x faster over DDS.
    clock_rate_hz: 100.0            # [Hz sim] /clock rate, in (0, physics_rate_hz]. Too low: sim-time timers elsewhere jitter.
    wheel_states_rate_hz: 100.0     # [Hz sim] /wheel_states, /ground_truth/odom, /bumper, in (0, physics_rate_hz]. Odometry and control cannot run faster.
    sonar_rate_hz: 25.0             # [Hz sim] sonar firing and /sonar/echo (P3-DX: 25 Hz per array, Pioneer 3 manual). Higher costs CPU, lower reacts late.
    seed: 42                        # [-] seed of slip and sonar noise (ChaCha8). Same seed, same run.
    # --- P3-DX body (Pioneer 3-DX datasheet unless noted) ---
    mass_kg: 9.0                    # [kg] M of eq. 3.17 (datasheet: 9 kg), > 0. Wrong: acceleration too fast or too slow.
    inertia_kgm2: 0.264             # [kg m^2] J of eq. 3.18: 9 kg as a 455 x 381 mm box, m(a^2+b^2)/12, > 0. Wrong: turns start too fast/slow.
    wheel_radius_m: 0.0975          # [m] datasheet: 195 mm wheels, > 0. Must equal odometry's, or odometry is scaled wrong.
    wheel_separation_m: 0.33        # [m] 381 mm body width less one 47 mm tyre, > 0. Must equal odometry's, or curves are wrong.
    robot_radius_m: 0.2             # [m] footprint disc, in (0, cell_size_m]. The one radius of every run (navigate.sh, demo.sh, executor_eval, tests
                                    #     read it here). The P3-DX is 381 mm wide; ARIA's RobotRadius 250 is half a 0.5 m cell: that disc touches every
                                    #     obstacle beside a cell centre, so any odometry error is a contact. Too small: clips corners unseen.
    # --- motors, eq. 3.17-3.18: per-wheel F = k e - b v summed: K_m = 2k, K_v = 2b, K_d = K_m L/4, K_w = K_v L^2/4 ---
    k_m_n_per_v: 4.5                # [N/V] K_m; top speed K_m*12/K_v = 1.2 m/s (datasheet), > 0. Wrong: top speed off.
    k_v_ns_per_m: 45.0              # [N s/m] K_v; M/K_v = 0.2 s mechanical time constant, > 0. Wrong: too sluggish or too snappy.
    k_d_nm_per_v: 0.37125           # [N m/V] K_d = K_m L/4, > 0. Wrong: turning gain inconsistent with the wheels.
    k_w_nms_per_rad: 1.225125       # [N m s/rad] K_w = K_v L^2/4 (wheels at +/-12 V: 7.27 rad/s), > 0. Wrong: as k_d_nm_per_v.
    battery_voltage_v: 12.0         # [V] each wheel saturates at +/- this (P3-DX 12 V batteries), > 0. Higher: faster than a real P3-DX.
    motor_watchdog_s: 0.5           # [s sim] motors off (0 V) if /motor_cmd is older (P3 firmware watchdog), >= 0, 0 = off. Off: a dead controller drives on.
    # --- wheel encoders ---
    encoder_ticks_per_rev: 19150    # [ticks] 500-tick encoders x 38.3:1 gears (Pioneer 3 manual), >= 1. Coarser: noisier odometry.
    wheel_slip_std: 0.01            # [fraction] per-wheel slip std, in [0, 0.5], 0 = none. Odometry drifts from ground truth by about this.
    wheel_slip_correlation_s: 0.5   # [s] duration of one slip draw, > 0. Longer: more systematic drift.
    # --- sonar ring (geometry: ARIA p3dx.p SonarUnit table, in the sonar crate) ---
    sonar_noise_std_m: 0.01         # [m] Gaussian range noise, >= 0. Should match sonar.yaml variance_m2 (= std^2).
    sonar_field_of_view_rad: 0.5236 # [rad] cone opening, 30 deg (Stage pioneer.inc p3dxsonar), in (0, pi). Should match sonar.yaml.
    sonar_max_range_m: 5.0          # [m] no echo (NaN) beyond this (Stage pioneer.inc), > 0.
    sonar_rays_per_cone: 5          # [rays] rays cast across each cone, in [1, 64]. 1 misses obstacles off the axis.
    speed_of_sound_mps: 343.0       # [m/s] for round-trip times (air, 20 C), > 0. Must equal sonar.yaml's or ranges are scaled.
    # --- world ---
    map_file: ""                    # [path] map_server YAML or ASCII map; "" = map_ascii or an empty arena. Missing/broken file stops the node.
    map_ascii: []                   # [rows] inline map, top row first, '#' occupied '.' free; [] = none. Not together with map_file.
    arena_rows: 10                  # [cells] rows of the empty arena when no map is given, in [1, 1000] (10 x 0.5 m: -2.5..2.5 m). More: gigabytes.
    arena_cols: 10                  # [cells] columns of the empty arena, in [1, 1000].
    cell_size_m: 0.5                # [m] cell size of the empty arena and map_ascii (seed: 0.5 m), > 0.
    start_x_m: 0.0                  # [m] start x in map; the disc must be free of obstacles or the node stops.
    start_y_m: 0.0                  # [m] start y in map.
    start_yaw_rad: 0.0              # [rad] start heading in map, 0 = facing +x.
    # --- names ---
    map_frame_id: map               # frame of /ground_truth/odom. Wrong: RViz cannot place the ground truth.
    base_frame_id: base_link        # child frame of /ground_truth/odom.
    frame_prefix: ""                # put before every frame id published (map, odom, base_link, arm frames), e.g. robot1/; no leading /. Wrong: two sims share frames. Read at start.
    left_wheel_joint: left_wheel_joint    # JointState name; must match odometry.yaml or no odometry is published.
    right_wheel_joint: right_wheel_joint  # JointState name; must match odometry.yaml.
    # --- the 3-DOF arm (seed 001; its geometry, limits and object: params/arm.yaml) ---
    arm_enabled: false              # [-] true: simulate the arm too: publishes /arm/joint_states, /arm/target, /arm/contact, follows /arm/joint_velocity_cmd,
                                    #     at 100 Hz of sim time, reset by /sim/reset. Off: no arm topics (launch_scripts/arm.sh turns it on).
    arm_params_file: params/arm.yaml  # [path] arm parameters (section `arm`); "" = built-in defaults (the same values, also used when this
                                    #     default file is missing). Must be the arm the policy was trained on, or policy_executor refuses it.
    arm_lockstep: false             # [-] true: before each arm step wait (up to lockstep_timeout_s, wall) for the /arm/joint_velocity_cmd
                                    #     answering the last /arm/joint_states (policy_executor answers each): the DDS run then equals
                                    #     `q_trainer evaluate` step for step at any real_time_factor. Off at rtf 0: the executor falls behind.
    arm_command_timeout_s: 0.5      # [s sim] a joint velocity command older than this stops the arm, >= 0, 0 = never. 0: a dead executor's arm drives on.
