//! `velocity_controller` node: `/cmd_vel` (Twist) + `/odom` twist → `/motor_cmd`
//! `[e_am, e_ad]`. With `control_trigger: odom` each `/odom` is answered by one `/motor_cmd`
//! (what the sim's lockstep waits for); with `timer`, at `control_rate_hz` on the node
//! clock; with `lockstep`, each `/odom` stamped t is answered once the `/cmd_vel_stamped`
//! stamped t (policy_executor's lockstep) has come, on that command.
//! Gains follow `ros2 param set` (bumpless); all logic is in the core ([`VelNode`]); this
//! wires it to its topics and runs it in the runtime's one loop.

use msgs::{Float64MultiArray, Odometry, Twist, TwistStamped};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, qos, smol};
use velocity_controller::Params;
use velocity_controller::node::{Input, Output, VelNode};

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("velocity_controller");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<Params>) -> Result<(), LoopError> {
    let cmd_vel = node.subscription::<Twist>("cmd_vel", qos::reliable(10))?;
    let odom = node.subscription::<Odometry>("odom", qos::reliable(10))?;
    let cmd_stamped = node.subscription::<TwistStamped>("cmd_vel_stamped", qos::reliable(10))?;
    let motor_cmd = node.publisher::<Float64MultiArray>("motor_cmd", qos::reliable(10))?;
    let mut core = VelNode::new(node.params(), cmd_vel.topic()).map_err(LoopError::core)?;
    let updates = node.param_updates();
    let log = node.logger().clone();
    let p = core.params();
    log.info(format!(
        "started: {} + {} -> {} (trigger {:?}, kp {} / {}, ki {} / {})",
        cmd_vel.topic(),
        odom.topic(),
        motor_cmd.topic(),
        p.control_trigger,
        p.kp_linear,
        p.kp_angular,
        p.ki_linear,
        p.ki_angular
    ));
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&cmd_stamped, Input::CmdStamped)
        .input(&cmd_vel, Input::CmdVel)
        .input(&odom, |o| Input::Odom(Box::new(o)))
        .param_updates(updates, Input::Params);
    wiring
        .run(&mut core, |out| match out {
            Output::MotorCmd(m) => motor_cmd.publish(m),
            // The loop logs the core's lines itself.
            Output::Log(_) => Ok(()),
        })
        .await?;
    Ok(())
}
