//! `sim` node: the simulated P3-DX base and, with `arm_enabled`, the 3-DOF arm.
//! `/motor_cmd` and `/arm/joint_velocity_cmd` in; `/clock`, `/wheel_states`, `/sonar/echo`,
//! `/ground_truth/odom`, `/bumper`, the arena as `/map` (latched), the `map → odom`
//! `/tf_static`, `/arm/joint_states`, `/arm/contact` and the latched `/arm/target` out; the
//! `/sim/reset` (std_srvs/Trigger) and `/sim/set_pose` (nav_msgs/srv/SetMap) services.
//! Topic names are relative (namespaced, remappable) except the global `/clock` and
//! `/tf_static`, as in ROS 2.
//!
//! All logic is in the core ([`sim::node_core::SimNode`]: the physics loop, its pacing,
//! lockstep and the services); this wires it to its endpoints and runs it in the runtime's
//! one loop.

use msgs::{
    Bool, Clock, Float64MultiArray, JointState, OccupancyGrid, Odometry, PointStamped,
    SetMapRequest, SetMapResponse, StringMsg, TfMessage, TriggerRequest, TriggerResponse,
};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, qos, smol};
use sim::World;
use sim::node_core::{ArmConfig, Input, Output, SimNode};

fn main() {
    let mut node = NodeRuntime::<sim::Params>::from_env("sim");
    // One line and status 2, as for a bad parameter: the node never runs half-configured.
    let refuse = |e: String| -> ! {
        eprintln!("sim: error: {e}");
        std::process::exit(2);
    };
    let world = World::from_params(node.params()).unwrap_or_else(|e| {
        refuse(match e {
            sim::SimError::Map(m) => format!("parameter 'map_file'/'map_ascii': {m}"),
            other => other.to_string(),
        })
    });
    let arm = ArmConfig::of(&node.params()).unwrap_or_else(|e| refuse(e.to_string()));
    let map_frame = node.frame(&world.params().map_frame_id);
    let core = SimNode::new(world, arm, map_frame).unwrap_or_else(|e| refuse(e.to_string()));
    if let Err(e) = smol::block_on(run(&mut node, core)) {
        node.logger().error(e.to_string());
        std::process::exit(1);
    }
}

/// The arm's endpoints.
struct ArmWires {
    cmd: node_runtime::Sub<Float64MultiArray>,
    joint_states: node_runtime::Pub<JointState>,
    target: node_runtime::Pub<PointStamped>,
    contact: node_runtime::Pub<StringMsg>,
}

async fn run(node: &mut NodeRuntime<sim::Params>, mut core: SimNode) -> Result<(), LoopError> {
    let tf_static = node.publisher::<TfMessage>("/tf_static", qos::tf_static())?;
    let map = node.publisher::<OccupancyGrid>("map", qos::transient_local(1))?;
    let motor_cmd = node.subscription::<Float64MultiArray>("motor_cmd", qos::reliable(10))?;
    let clock = node.publisher::<Clock>("/clock", qos::clock())?;
    let wheel_states = node.publisher::<JointState>("wheel_states", qos::reliable(10))?;
    let echo = node.publisher::<Float64MultiArray>("sonar/echo", qos::sensor_data())?;
    let ground_truth = node.publisher::<Odometry>("ground_truth/odom", qos::reliable(10))?;
    let bumper = node.publisher::<Bool>("bumper", qos::reliable(10))?;
    let reset =
        node.service_server::<TriggerRequest, TriggerResponse>("sim/reset", "std_srvs", "Trigger")?;
    let set_pose =
        node.service_server::<SetMapRequest, SetMapResponse>("sim/set_pose", "nav_msgs", "SetMap")?;
    let arm = if node.params().arm_enabled {
        Some(ArmWires {
            cmd: node.subscription("arm/joint_velocity_cmd", qos::reliable(10))?,
            joint_states: node.publisher("arm/joint_states", qos::reliable(10))?,
            target: node.publisher("arm/target", qos::transient_local(1))?,
            contact: node.publisher("arm/contact", qos::reliable(10))?,
        })
    } else {
        None
    };
    let updates = node.param_updates();
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&motor_cmd, Input::MotorCmd)
        .deferred_service(&reset, Input::Reset, Output::reset_response)
        .deferred_service(
            &set_pose,
            |id, r| Input::SetPose(id, Box::new(r)),
            Output::set_pose_response,
        )
        .param_updates(updates, |p| Input::Params(Box::new(p)));
    if let Some(a) = &arm {
        wiring.input(&a.cmd, Input::ArmCmd);
    }
    wiring
        .run(&mut core, |out| match out {
            Output::Clock(m) => clock.publish(m),
            Output::WheelStates(m) => wheel_states.publish(m),
            Output::Echo(m) => echo.publish(m),
            Output::GroundTruth(m) => ground_truth.publish(*m),
            Output::Bumper(m) => bumper.publish(m),
            Output::Map(m) => map.publish(*m),
            Output::TfStatic(m) => tf_static.publish(m),
            // The core has an arm exactly when `arm_enabled`, as the wires.
            Output::ArmTarget(m) => arm.as_ref().map_or(Ok(()), |a| a.target.publish(m)),
            Output::ArmContact(m) => arm.as_ref().map_or(Ok(()), |a| a.contact.publish(m)),
            Output::ArmJointStates(m) => arm.as_ref().map_or(Ok(()), |a| a.joint_states.publish(m)),
            // Taken out by the loop: log lines, and the responses by the service wiring.
            Output::Log(_) | Output::Reset(..) | Output::SetPose(..) => Ok(()),
        })
        .await
}
