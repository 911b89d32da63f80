//! DDS interface of the simulated P3-DX base: `/motor_cmd` in; `/clock`, `/wheel_states`,
//! `/sonar/echo`, `/ground_truth/odom`, `/bumper`, the arena as `/map` (latched) and the
//! `map → odom` `/tf_static` out;
//! the `/sim/reset` and `/sim/set_pose` (nav_msgs/srv/SetMap) services. Topic names are relative (namespaced, remappable) except the
//! global `/clock` and `/tf_static`, as in ROS 2.

use std::time::Duration;

use msgs::{
    Bool, Clock, Float64MultiArray, JointState, OccupancyGrid, Odometry, SetMapRequest,
    SetMapResponse, TfMessage, TriggerRequest, TriggerResponse,
};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{Logger, NodeRuntime, Pub, ServiceServer, Shutdown, Sub, WireError, qos, smol};
use sim::{StepEvents, World};

/// The odometry frame the sim pins to `map` (DESIGN.md: without localisation they coincide).
const ODOM_FRAME_ID: &str = "odom";

/// Publishers, subscription and service of the base.
pub struct BaseIo {
    motor_cmd: Sub<Float64MultiArray>,
    clock: Pub<Clock>,
    wheel_states: Pub<JointState>,
    echo: Pub<Float64MultiArray>,
    ground_truth: Pub<Odometry>,
    bumper: Pub<Bool>,
    reset: ServiceServer<TriggerRequest, TriggerResponse>,
    set_pose: ServiceServer<SetMapRequest, SetMapResponse>,
    /// The map frame as published (with the node's `frame_prefix`): `/sim/set_pose` poses
    /// are given in it.
    map_frame: String,
    _tf_static: Pub<TfMessage>,
    /// `/map`, published again when `/sim/set_pose` brings a new one.
    map: Pub<OccupancyGrid>,
    /// The last `/sim/set_pose` applied and its sim time [ns]: the same request again at
    /// the same sim time (a caller's retry after a lost reply) is answered, not applied
    /// twice (each placement fires the sonar, whose noise draws the run depends on).
    last_set_pose: std::cell::RefCell<Option<(i64, SetMapRequest)>>,
}

impl BaseIo {
    /// Creates the endpoints and publishes the static `map → odom` and the arena as `/map`
    /// (transient local, depth 1: a late subscriber gets it once).
    pub fn new(node: &mut NodeRuntime<sim::Params>, world: &World) -> Result<BaseIo, WireError> {
        let tf_static = node.publisher::<TfMessage>("/tf_static", qos::tf_static())?;
        tf_static.publish(sim::map_to_odom(world, ODOM_FRAME_ID))?;
        let map = node.publisher::<OccupancyGrid>("map", qos::transient_local(1))?;
        map.publish(gridmap::ros::arena_grid(
            world.map(),
            msgs::Time::from_nanos(world.time_ns()),
            &world.params().map_frame_id,
        ))?;
        Ok(BaseIo {
            motor_cmd: node.subscription("motor_cmd", qos::reliable(10))?,
            clock: node.publisher("/clock", qos::clock())?,
            wheel_states: node.publisher("wheel_states", qos::reliable(10))?,
            echo: node.publisher("sonar/echo", qos::sensor_data())?,
            ground_truth: node.publisher("ground_truth/odom", qos::reliable(10))?,
            bumper: node.publisher("bumper", qos::reliable(10))?,
            reset: node.service_server("sim/reset", "std_srvs", "Trigger")?,
            set_pose: node.service_server("sim/set_pose", "nav_msgs", "SetMap")?,
            map_frame: node.frame(&world.params().map_frame_id),
            _tf_static: tf_static,
            map,
            last_set_pose: std::cell::RefCell::new(None),
        })
    }

    /// Takes every `/motor_cmd` waiting, oldest first.
    pub fn take_motor_commands(&self) -> Result<Vec<Float64MultiArray>, WireError> {
        let mut out = Vec::new();
        while let Some(m) = self.motor_cmd.try_recv()? {
            out.push(m);
        }
        Ok(out)
    }

    /// Waits up to `timeout` (wall) for the next `/motor_cmd`; `None` on timeout or
    /// shutdown.
    pub async fn next_motor_command(
        &self,
        timeout: Duration,
        shutdown: &Shutdown,
    ) -> Result<Option<Float64MultiArray>, WireError> {
        Ok(select! {
            m = self.motor_cmd.recv().fuse() => Some(m?),
            _ = FutureExt::fuse(smol::Timer::after(timeout)) => None,
            () = shutdown.wait().fuse() => None,
        })
    }

    /// Publishes what the step made due. `/wheel_states` goes first: the loop's round trip
    /// (odometry → controller → `/motor_cmd`) starts with it, and every publish queues behind
    /// the previous one in the DDS event loop.
    /// With `bumper_first` (lockstep) `/bumper` goes before `/wheel_states` instead.
    pub fn publish_step(
        &self,
        world: &World,
        events: StepEvents,
        bumper_first: bool,
    ) -> Result<(), WireError> {
        if events.wheel_states_due && bumper_first {
            self.bumper.publish(sim::bumper_msg(world))?;
        }
        if events.wheel_states_due {
            self.wheel_states.publish(sim::wheel_states_msg(world))?;
        }
        if events.clock_due {
            self.clock.publish(sim::clock_msg(world))?;
        }
        if events.wheel_states_due {
            self.ground_truth.publish(sim::ground_truth_msg(world))?;
            if !bumper_first {
                self.bumper.publish(sim::bumper_msg(world))?;
            }
        }
        if events.sonar_fired {
            self.echo.publish(sim::echo_msg(world))?;
        }
        Ok(())
    }

    /// Lockstep, while the sim waits for the answer to the period just published: that
    /// period's topics again, `/bumper` only if `with_bumper` (the start hold).
    pub fn resend_step(
        &self,
        world: &World,
        events: StepEvents,
        with_bumper: bool,
    ) -> Result<(), WireError> {
        if with_bumper {
            self.publish_step(world, events, true)
        } else {
            self.wheel_states.publish(sim::wheel_states_msg(world))?;
            if events.clock_due {
                self.clock.publish(sim::clock_msg(world))?;
            }
            self.ground_truth.publish(sim::ground_truth_msg(world))?;
            if events.sonar_fired {
                self.echo.publish(sim::echo_msg(world))?;
            }
            Ok(())
        }
    }

    /// Answers waiting `/sim/reset` calls; returns how many (the arm resets on them too).
    pub fn serve_reset(&self, world: &mut World, log: &Logger) -> Result<usize, WireError> {
        let served = self.reset.serve_pending(|_req| {
            world.reset();
            // The start of the parameters, or of the last `/sim/set_pose` with a map.
            let p = world.pose();
            let message = format!(
                "robot back at ({}, {}) yaw {} at sim time {:.3} s; encoders keep their counts",
                p.x_m,
                p.y_m,
                p.yaw_rad,
                world.time_s()
            );
            log.info(format!("/sim/reset: {message}"));
            TriggerResponse {
                success: true,
                message,
            }
        })?;
        Ok(served)
    }
}

impl BaseIo {
    /// Answers waiting `/sim/set_pose` calls: the robot at rest at the pose (in a new arena
    /// if the request carries a map, which then goes out on `/map`), or `success: false`
    /// with the reason logged as a warning (also on `/rosout`: SetMap's response has no
    /// message field). Returns how many poses were set.
    pub fn serve_set_pose(&self, world: &mut World, log: &Logger) -> Result<usize, WireError> {
        let mut set = 0;
        let mut new_map = false;
        self.set_pose.serve_pending(|req| {
            let now_ns = world.time_ns();
            if self
                .last_set_pose
                .borrow()
                .as_ref()
                .is_some_and(|(t, last)| *t == now_ns && *last == req)
            {
                log.info(format!(
                    "/sim/set_pose: the same request again at sim time {:.3} s: answered, already applied",
                    world.time_s()
                ));
                return SetMapResponse { success: true };
            }
            // Only logged: the request's own fault or the world's refusal, as text.
            let result = odometry::pose_of_set_pose(&req, &self.map_frame)
                .map_err(|e| e.to_string())
                .and_then(|pose| {
                    match sim::map_of_set_pose(&req.map, &self.map_frame)? {
                        None => world.set_pose(pose),
                        Some(map) => world.set_map_and_pose(map, pose),
                    }
                    .map(|()| pose)
                    .map_err(|e| e.to_string())
                });
            match result {
                Ok(pose) => {
                    set += 1;
                    *self.last_set_pose.borrow_mut() = Some((now_ns, req.clone()));
                    let with_map = !req.map.data.is_empty();
                    new_map |= with_map;
                    log.info(format!(
                        "/sim/set_pose: robot at rest at ({:.3}, {:.3}) yaw {:.3} at sim time {:.3} s{}; encoders keep their counts",
                        pose.x_m,
                        pose.y_m,
                        pose.yaw_rad,
                        world.time_s(),
                        if with_map {
                            format!(
                                ", in a new {}×{} arena ({} free cells)",
                                world.map().rows(),
                                world.map().cols(),
                                world.map().free_cells().len()
                            )
                        } else {
                            String::new()
                        }
                    ));
                    SetMapResponse { success: true }
                }
                Err(why) => {
                    log.warn(format!("/sim/set_pose refused: {why}"));
                    SetMapResponse { success: false }
                }
            }
        })?;
        if new_map {
            self.map.publish(gridmap::ros::arena_grid(
                world.map(),
                msgs::Time::from_nanos(world.time_ns()),
                &world.params().map_frame_id,
            ))?;
        }
        Ok(set)
    }
}

/// Puts a `/motor_cmd` in force; a malformed or non-finite one is refused with a warning
/// (the previous command stays).
pub fn apply_motor_command(world: &mut World, msg: &Float64MultiArray, log: &Logger) {
    let result =
        sim::motor_command_from_msg(msg).and_then(|(am, ad)| world.set_motor_command(am, ad));
    if let Err(e) = result {
        log.warn(e);
    }
}
