//! `odometry` node: `/wheel_states` → `/odom` (nav_msgs/Odometry, `odom` → `base_link`) and
//! the same transform on `/tf`, stamped with the wheel states' stamp; `~/reset`
//! (std_srvs/Trigger) puts the estimate back at the `odom` origin, as after `/sim/reset`;
//! `~/set_pose` (nav_msgs/srv/SetMap, the pose alone) re-seeds it at a pose in `odom`, as
//! after `/sim/set_pose` (`map` and `odom` coincide).
//! All logic is in the `odometry` crate's core ([`odometry::OdometryNode`]).

use msgs::{
    JointState, Odometry, SetMapRequest, SetMapResponse, TfMessage, TriggerRequest, TriggerResponse,
};
use node_runtime::futures::{FutureExt, StreamExt, select};
use node_runtime::{NodeRuntime, qos, smol};
use odometry::OdometryNode;

fn main() {
    let mut node = NodeRuntime::<odometry::Params>::from_env("odometry");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<odometry::Params>) -> Result<(), String> {
    let mut core = OdometryNode::new(node.params()).map_err(|e| e.to_string())?;
    let wheels = node.subscription::<JointState>("wheel_states", qos::reliable(10))?;
    let odom = node.publisher::<Odometry>("odom", qos::reliable(10))?;
    let tf = node.publisher::<TfMessage>("/tf", qos::tf())?;
    let reset =
        node.service_server::<TriggerRequest, TriggerResponse>("~/reset", "std_srvs", "Trigger")?;
    let set_pose =
        node.service_server::<SetMapRequest, SetMapResponse>("~/set_pose", "nav_msgs", "SetMap")?;
    let odom_frame = node.frame(&core.params().odom_frame_id);
    let mut set_pose_requests = Box::pin(set_pose.requests());
    let (log, shutdown) = (node.logger().clone(), node.shutdown().clone());
    let updates = node.param_updates();
    let mut reset_requests = Box::pin(reset.requests());
    log.info(format!("started: {} -> {}", wheels.topic(), odom.topic()));
    // The last error logged, so a stream of identical bad inputs gives one line.
    let mut last_error: Option<String> = None;
    // The last `/odom` and the `/wheel_states` stamp it came from: the same period sent
    // again (the sim's lockstep start hold, for nodes that joined late) is no new
    // measurement: the same `/odom` goes out again, not integrated twice.
    let mut last: Option<(msgs::Time, Odometry)> = None;
    loop {
        select! {
            m = wheels.recv().fuse() => {
                let m = m?;
                if let Some((_, o)) = last.as_ref().filter(|(s, _)| *s == m.header.stamp) {
                    odom.publish(o.clone())?;
                    continue;
                }
                match core.on_wheel_states(&m) {
                    Ok((o, t)) => {
                        last_error = None;
                        last = Some((m.header.stamp, o.clone()));
                        odom.publish(o)?;
                        if let Some(t) = t {
                            tf.publish(t)?;
                        }
                    }
                    Err(e) => {
                        let e = e.to_string();
                        if last_error.as_deref() != Some(e.as_str()) {
                            log.warn(format!("/wheel_states refused: {e}"));
                            last_error = Some(e);
                        }
                    }
                }
            }
            r = reset_requests.select_next_some() => {
                let pending = r?;
                core.reset();
                let message = "odometry back at the odom origin; the next /wheel_states is the new encoder reference";
                log.info(format!("{}: {message}", reset.name()));
                reset.respond(pending, TriggerResponse { success: true, message: message.into() })?;
            }
            r = set_pose_requests.select_next_some() => {
                let pending = r?;
                let success = match odometry::pose_from_set_pose(&pending.request, &odom_frame) {
                    Ok(pose) => {
                        core.reset_to(pose);
                        log.info(format!(
                            "{}: estimate at ({:.3}, {:.3}) yaw {:.3}; the next /wheel_states is the new encoder reference",
                            set_pose.name(), pose.x_m, pose.y_m, pose.yaw_rad
                        ));
                        true
                    }
                    Err(why) => {
                        log.warn(format!("{} refused: {why}", set_pose.name()));
                        false
                    }
                };
                set_pose.respond(pending, SetMapResponse { success })?;
            }
            p = updates.recv().fuse() => {
                let Ok(p) = p else { continue };
                core = OdometryNode::new(p).map_err(|e| e.to_string())?;
                log.warn("parameters changed at run time: the estimate restarts at the odom origin");
            }
            () = shutdown.wait().fuse() => break,
        }
    }
    log.info("shutting down");
    Ok(())
}
