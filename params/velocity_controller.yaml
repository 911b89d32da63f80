# Inner-loop PI velocity controller (seed 002, section 3.3.2, eq. 3.19-3.22):
# /cmd_vel + /odom twist -> /motor_cmd [e_am, e_ad] volts (e_am = mean, e_ad = right - left).
# Gains can be set at run time (ros2 param set); invalid gains are refused with the reason.
# A NaN/inf /cmd_vel is refused with a warning and the last valid command stays in force
# (and still times out). Every key is optional (these are the defaults).
# Every other key can be set at run time too: the controller restarts at rest with it.
velocity_controller:
  ros__parameters:
    # Gains tuned on sim.yaml's plant: linear poles -5, -10 1/s; angular about -5.2, -13.5 1/s.
    kp_linear: 20.0                     # [V/(m/s)] K_P1, >= 0. High: oscillates and saturates; low: sluggish.
    ki_linear: 100.0                    # [V/m] K_I1, >= 0. 0: a 33 % steady-state speed error remains; high: overshoot.
    kp_angular: 10.0                    # [V/(rad/s)] K_P2, >= 0. As kp_linear, for turning.
    ki_angular: 50.0                    # [V/rad] K_I2, >= 0. 0: a 25 % steady-state turn-rate error remains.
    battery_voltage_v: 12.0             # [V] no wheel beyond +/- this (P3-DX 12 V), > 0. Above the real battery: integrator winds up.
    max_linear_velocity_mps: 1.2        # [m/s] |V| command limit (datasheet top speed), > 0.
    max_angular_velocity_radps: 5.236   # [rad/s] |w| command limit (datasheet 300 deg/s), > 0.
    max_linear_acceleration_mps2: 1.5   # [m/s^2] reference ramp, >= 0, 0 = unlimited. High: steps saturate the motors.
    max_angular_acceleration_radps2: 6.0  # [rad/s^2] angular reference ramp, >= 0, 0 = unlimited.
    cmd_vel_timeout_s: 0.5              # [s] older command brakes to zero, >= 0, 0 disables. Disabled: a dead teleop drives on.
    odom_timeout_s: 0.5                 # [s] no /odom newer than this: 0 V, integrators emptied; >= 0, 0 disables. Disabled: dead odometry = full speed.
    control_rate_hz: 100.0              # [Hz] PI update rate, in [1, 1000]. Too slow for the 0.2 s motor: oscillation.
    control_trigger: odom               # odom | timer | lockstep. odom: one /motor_cmd answers each /odom, dt from its stamps (the sim's lockstep waits for it);
                                        #   timer: at control_rate_hz on the node clock with the latest /odom (not usable with lockstep);
                                        #   lockstep: as odom, but each /odom stamped t waits for policy_executor's /cmd_vel_stamped stamped t (its
                                        #   lockstep mode) and applies that command: the loop is a function of sim time. /cmd_vel is then ignored.
    cmd_wait_timeout_s: 10.0            # [s wall] > 0. lockstep: longest wait for that /cmd_vel_stamped, then answer on the last command (one warning,
                                        #   no more waits until one comes). Must exceed policy_executor's lockstep waits, stay below the sim's lockstep_timeout_s.
