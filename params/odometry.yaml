# Odometry (seed 002, kinematics block 3.3.4): /wheel_states -> V, w (eq. 3.3, 3.5) -> pose
# by exact-arc integration -> /odom (odom -> base_link) and /tf. Every key is optional.
# Every key can be set at run time (ros2 param set): the estimate restarts at the odom origin.
odometry:
  ros__parameters:
    wheel_radius_m: 0.0975              # [m] R, > 0 (P3-DX 195 mm wheels). Wrong: distances scaled wrong. Must equal sim.yaml's.
    wheel_separation_m: 0.33            # [m] L, > 0. Wrong: the robot will not behave correctly in curves. Must equal sim.yaml's.
    left_wheel_joint: left_wheel_joint    # JointState name of the left wheel. Wrong: no odometry is published.
    right_wheel_joint: right_wheel_joint  # JointState name of the right wheel, different from the left.
    integrate_from: position            # position | velocity. Encoder deltas (no accumulation of quantisation) or velocity x dt.
    odom_frame_id: odom                 # frame of the pose. Wrong: tf2 cannot connect map -> odom -> base_link.
    base_frame_id: base_link            # child frame. Wrong: sensors on base_link float free.
    frame_prefix: ""                    # put before every frame id published (odom, base_link), e.g. robot1/; no leading /. Wrong: two robots share odom/base_link. Read at start.
    enable_odom_tf: true                # publish odom -> base_link on /tf; off only if another node publishes it.
    pose_covariance_diagonal: [0.001, 0.001, 0.001, 0.001, 0.001, 0.01]   # [m^2, rad^2] x y z rx ry rz, each >= 0 (diff_drive_controller defaults).
    twist_covariance_diagonal: [0.001, 0.001, 0.001, 0.001, 0.001, 0.01]  # [(m/s)^2, (rad/s)^2] each >= 0.
