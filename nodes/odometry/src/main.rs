//! `odometry` node: `/wheel_states` → `/odom` (nav_msgs/Odometry, `odom` → `base_link`) and
//! the same transform on `/tf`, stamped with the wheel states' stamp; `~/reset`
//! (std_srvs/Trigger) puts the estimate back at the `odom` origin, as after `/sim/reset`;
//! `~/set_pose` (nav_msgs/srv/SetMap, the pose alone) re-seeds it at a pose in `odom`, as
//! after `/sim/set_pose` (`map` and `odom` coincide).
//! All logic is in the core ([`OdomNode`]); this wires it to its endpoints and runs it in
//! the runtime's one loop.

use msgs::{
    JointState, Odometry, SetMapRequest, SetMapResponse, TfMessage, TriggerRequest, TriggerResponse,
};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, qos, smol};
use odometry::node::{Input, OdomNode, Output};

fn main() {
    let mut node = NodeRuntime::<odometry::Params>::from_env("odometry");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<odometry::Params>) -> Result<(), LoopError> {
    let wheels = node.subscription::<JointState>("wheel_states", qos::reliable(10))?;
    let odom = node.publisher::<Odometry>("odom", qos::reliable(10))?;
    let tf = node.publisher::<TfMessage>("/tf", qos::tf())?;
    let reset =
        node.service_server::<TriggerRequest, TriggerResponse>("~/reset", "std_srvs", "Trigger")?;
    let set_pose =
        node.service_server::<SetMapRequest, SetMapResponse>("~/set_pose", "nav_msgs", "SetMap")?;
    let mut core = OdomNode::new(node.params(), node.frame_prefix())
        .map_err(LoopError::core)?
        .with_service_names(reset.name(), set_pose.name());
    let updates = node.param_updates();
    let log = node.logger().clone();
    log.info(format!("started: {} -> {}", wheels.topic(), odom.topic()));
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&wheels, Input::WheelStates)
        .service(&reset, |_| Input::Reset, Output::reset_response)
        .service(
            &set_pose,
            |r| Input::SetPose(Box::new(r)),
            Output::set_pose_response,
        )
        .param_updates(updates, Input::Params);
    wiring
        .run(&mut core, |out| match out {
            Output::Odom(o) => odom.publish(*o),
            Output::Tf(t) => tf.publish(t),
            // The loop logs the core's lines itself.
            Output::Log(_) => Ok(()),
            // Taken out by the service wiring; none is left over.
            Output::Reset(_) | Output::SetPose(_) => Ok(()),
        })
        .await?;
    Ok(())
}
