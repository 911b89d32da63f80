//! `policy_executor` node: `/goal_pose` + `/odom` + `/sonar/range_NN` + `/bumper` →
//! `/cmd_vel`, `/executor/status`, `/executor/path`, `/executor/sensed_map`. All decisions
//! are in the crate's core ([`policy_executor::Executor`]); without lockstep the node is
//! [`ExecutorNode`] in the runtime's one loop, in lockstep
//! [`policy_executor::lockstep_node::LockstepNode`] in the same loop ([`lockstep_run`]);
//! this file wires topics to them.

use msgs::{Bool, Odometry, Path, PoseStamped, StringMsg, Twist};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, qos, smol};
use policy_executor::lockstep_run;
use policy_executor::node::{ExecutorNode, Input, Output, Topics};
use policy_executor::{Executor, Params, load};

fn main() {
    let mut node = NodeRuntime::<Params>::from_env("policy_executor");
    if node.params().task == policy_executor::ExpectedTask::Arm {
        std::process::exit(policy_executor::arm_mode::main(&mut node));
    }
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<Params>) -> Result<(), LoopError> {
    let params = node.params();
    let loaded = load(&params);
    match &loaded {
        Ok(l) => node.logger().info(format!(
            "policy {} ({}, {} states × {} actions) on a {}×{} grid of {} m",
            params.policy_files.join(", "),
            l.task.name(),
            l.policies[0].n_states(),
            l.policies[0].n_actions(),
            params.grid_rows,
            params.grid_cols,
            params.cell_size_m
        )),
        Err(e) => node
            .logger()
            .error(format!("policy refused: {e}; every goal will fail")),
    }
    let exec = Executor::new(params.clone(), loaded).with_frame_prefix(node.frame_prefix());
    if params.lockstep {
        return lockstep_run::run_node(node, &params, exec).await;
    }

    let odom = node.subscription::<Odometry>("odom", qos::reliable(10))?;
    let goal = node.subscription::<PoseStamped>("goal_pose", qos::reliable(10))?;
    let bumper = node.subscription::<Bool>("bumper", qos::reliable(10))?;
    let ranges = lockstep_run::ring_subscriptions(node)?;
    let cmd_vel = node.publisher::<Twist>("cmd_vel", qos::reliable(10))?;
    let status = node.publisher::<StringMsg>("executor/status", qos::transient_local(1))?;
    let path = node.publisher::<Path>("executor/path", qos::reliable(1))?;
    let sensed_map =
        node.publisher::<msgs::OccupancyGrid>("executor/sensed_map", qos::transient_local(1))?;
    let topics = Topics {
        odom: odom.topic().to_owned(),
        ranges: ranges.iter().map(|r| r.topic().to_owned()).collect(),
    };
    let mut core = ExecutorNode::new(exec, &params.map_frame_id, topics);
    let log = node.logger().clone();
    log.info(format!(
        "waiting for goals on {} (use_sim_time {})",
        goal.topic(),
        node.use_sim_time()
    ));
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&odom, |o| Input::Odom(Box::new(o)))
        .input(&goal, Input::Goal)
        .input(&bumper, |b| Input::Bumper(b.data));
    for (i, r) in ranges.iter().enumerate() {
        wiring.input(r, move |m| Input::Range(i, m));
    }
    wiring
        .run(&mut core, |out| match out {
            Output::CmdVel(t) => cmd_vel.publish(t),
            Output::Status(s) => status.publish(s),
            Output::Path(p) => path.publish(p),
            Output::SensedMap(m) => sensed_map.publish(m),
            // The loop logs the core's lines itself.
            Output::Log(_) => Ok(()),
        })
        .await?;
    Ok(())
}
