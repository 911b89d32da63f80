# The simulated 3-DOF arm (seed 001, section 3: base yaw, shoulder and elbow revolute joints)
# and its cylindrical object. Read by `sim` (arm kinematics, contacts, /arm/* topics) and, for
# the policy's arm identity, by `q_trainer train --task arm` and `policy_executor` (arm mode).
# A policy file records these values: a policy trained on one arm is refused on another.
# Frame: arm_base (origin on the ground at the base axis, x forward, z up). Angles: 0 = the
# arm stretched straight up (the reset pose); positive shoulder/elbow tilt it forward, down.
# Every key is optional (these are the defaults); an unknown key or out-of-range value stops
# the node at start with the key, the file and the expected range.
arm:
  ros__parameters:
    # [m] height of the shoulder axis above the ground, > 0. Wrong: the reach towards the
    # ground is off, the gripper hits the ground (or never gets down to the object).
    base_height_m: 0.25
    # [m] shoulder → elbow, > 0. Wrong: forward kinematics and so every contact are off.
    upper_arm_length_m: 0.35
    # [m] elbow → wrist (gripper root), > 0. Wrong: as upper_arm_length_m.
    forearm_length_m: 0.30
    # [m] wrist → gripper tip along the forearm, > 0. Wrong: the gripper touch ("gripper
    # only" goal) is detected too early or too late.
    gripper_length_m: 0.10
    # [m] radius of the upper-arm and forearm capsules, in (0, half the shorter link].
    # Too small: the arm passes through the object edge; too large: phantom touches.
    link_radius_m: 0.03
    # [m] half width of the gripper box (its capsule radius), in (0, gripper_length_m].
    # Wrong: gripper touches and the ground check (the draft's gripBBox.min.z) are off.
    gripper_half_width_m: 0.03
    # [rad] lower joint limits [base, shoulder, elbow], each in [-π, 0]. Wrong: the arm
    # folds into itself, or cannot reach the object.
    joint_min_rad: [-2.8, -1.8, -2.5]
    # [rad] upper joint limits [base, shoulder, elbow], each in [0, π], above the minimum.
    joint_max_rad: [2.8, 1.8, 2.5]
    # [rad/s] magnitude limit of each commanded joint velocity [base, shoulder, elbow],
    # in (0, 20]. Commands beyond it are clamped. Must be ≥ the learner's VELOCITY_MAX
    # (1.0), else the trained policy moves slower than it learned to and misses.
    joint_velocity_limit_radps: [1.5, 1.5, 1.5]
    # [m] the draft's groundContact (seed 001 §4 listing, 0.05 there): any arm part whose
    # lowest point is below this height is in ground contact (episode lost). In
    # [0, base_height_m). Too large: legal reaches count as ground hits.
    ground_contact_m: 0.05
    # [m] radius of the cylindrical object, in (0, 1]. Wrong: touches are misjudged.
    object_radius_m: 0.04
    # [m] height of the object standing on the ground, above ground_contact_m +
    # gripper_half_width_m (else the gripper cannot touch it without ground contact).
    object_height_m: 0.15
    # [bool] re-place the object at random on every reset (/sim/reset) within the ranges
    # below; false puts it back at the fixed place. Wrong: a policy trained on random
    # placements is evaluated on one spot (or vice versa).
    object_randomise: true
    # [m] fixed placement: horizontal distance of the object axis from the base axis, in
    # (object_radius_m + link_radius_m, reach + object_radius_m]; reach = upper arm +
    # forearm + gripper = 0.75 m by default.
    object_distance_m: 0.50
    # [rad] fixed placement: bearing from arm_base x, counter-clockwise, in [-π, π].
    object_bearing_rad: 0.0
    # [m] random placement: distance drawn uniformly in [min, max] ("along the arm's
    # reach"); same range as object_distance_m. Outside what was trained: accuracy drops.
    object_distance_min_m: 0.30
    object_distance_max_m: 0.70
    # [rad] random placement: bearing drawn uniformly in [min, max], in [-π, π]; 0, 0 = the
    # object always in front of the arm, as in seed 001 §3.
    object_bearing_min_rad: 0.0
    object_bearing_max_rad: 0.0
    # [1] seed of the sim's object-placement RNG (ChaCha8), an integer ≥ 0. Same seed →
    # same sequence of placements.
    object_seed: 6
