# Sonar driver: /sonar/echo (16 round-trip times, NaN = no echo) -> /sonar/range_00..15
# (sensor_msgs/Range, frame sonar_NN, ULTRASOUND) and the ring geometry on /tf_static.
# Out of range as sensor_msgs/Range documents: +inf = nothing within max_range (or no
# echo), -inf = closer than min_range. Every key is optional (these are the defaults).
# Every key can be set at run time (ros2 param set): the driver restarts with a new filter history.
sonar:
  ros__parameters:
    speed_of_sound_mps: 343.0   # [m/s] range = c t / 2, > 0. Wrong: every range scaled; must equal sim.yaml's.
    min_range_m: 0.1            # [m] closer readings -> -inf (Stage pioneer.inc: 0.1 m), >= 0, < max_range_m. Too small: ringing passes as obstacles.
    max_range_m: 5.0            # [m] farther readings and no echo -> +inf (Stage pioneer.inc: 5 m), > min_range_m.
    field_of_view_rad: 0.5236   # [rad] cone opening written into Range (30 deg), in (0, pi). Wrong: cone-aware consumers misplace obstacles.
    variance_m2: 0.0001         # [m^2] range variance written into Range (sim noise 1 cm std), >= 0. Wrong: filters over/under-trust sonar.
    filter: median              # none | median. Median over the last median_window readings hides single drop-outs and spikes.
    median_window: 3            # [readings] median window, 1..15. Long: obstacles appear late (window / 25 Hz).
    base_frame_id: base_link    # parent frame of sonar_NN on /tf_static. Wrong: ranges cannot be placed on the robot.
    frame_prefix: ""            # put before every frame id published (base_link, sonar_NN), e.g. robot1/; no leading /. Wrong: two robots share sonar frames. Read at start.
