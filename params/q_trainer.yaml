# q_trainer node parameters (ROS 2 format). The same names are the command-line flags of
# `q_trainer train`; a flag given on the command line wins.
# Read at start only: every key is read-only while training (a ros2 param set is refused).
q_trainer:
  ros__parameters:
    # Which problem: task1 | task2 | task3 | arm (the arm of seed 001, trained by the arm
    # crate's tile-coded Q-learning).
    task: task3
    # Task 3 state: options (seed 002 §5.2.2, the default) or report (the four sonar bits).
    # With `report` the policy fails on cluttered maps: the report's state cannot escape
    # non-convex obstacles.
    state: options
    # Arm goal: any (any part of the arm touches the object) or gripper (the gripper only),
    # and the arm's parameters file (ROS 2 params, section `arm`).
    goal: any
    arm_params: params/arm.yaml
    # seed-faithful (the report's greedy, α = 1, −∞ loop) or epsilon-greedy.
    mode: seed-faithful
    # Arena size in cells (square) and cell size [m]. Wrong values give a policy the
    # executor refuses (grid mismatch).
    grid: 10
    cell_size_m: 0.5
    # Task 2 map file (map_server .yaml or ASCII .txt) and goal cell "M,N" (row 0 = top).
    map: params/maps/task2_fixed.txt
    goal_cell: "5,5"
    # Training episodes; too few and the greedy policy does not reach the goal from
    # every start (train reports "converged no").
    episodes: 200000
    # Steps per episode (the report's step_max); too small and far starts never arrive.
    step_max: 40
    # Discount γ (the report's 0.95); near 0 the robot becomes short-sighted.
    gamma: 0.95
    # Step size α for epsilon-greedy (seed-faithful uses 1).
    alpha: 0.5
    # ε schedule: E, linear:START:END:EPISODES or exp:START:END:DECAY.
    epsilon: "linear:1.0:0.05:100000"
    # Seed of every random draw (same seed → same policy file table).
    seed: 1
    # Worker threads for task 3 (rounds merged deterministically).
    threads: 2
    # Stop at the first convergence check that passes (the greedy policy succeeds from
    # every start), before `episodes`.
    until_converged: false
    # Task 3, epsilon-greedy: back up the expectation over obstacle draws.
    expected_obstacles: false
    # Highest rate at which /trainer/progress is published [Hz], > 0.
    progress_rate_hz: 10.0
    # Output policy file and optional learning-curve PNG.
    out: target/policies/task3_options.policy
    plot: ""
    # CSV of every training episode (episode, wall_s, return, success_last100), for
    # `q_trainer curves`; "" = none.
    episode_log: ""
