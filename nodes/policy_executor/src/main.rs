//! `policy_executor` node: `/goal_pose` + `/odom` + `/sonar/range_NN` + `/bumper` →
//! `/cmd_vel`, `/executor/status`, `/executor/path`, `/executor/sensed_map`. All decisions
//! are in the crate's core ([`policy_executor::Executor`]); without lockstep the node is
//! [`ExecutorNode`] in the runtime's one loop, in lockstep the chain's loop
//! ([`lockstep_run`]); this file wires topics to them.

use std::time::Duration;

use msgs::{Bool, Odometry, Path, PoseStamped, StringMsg, Twist, TwistStamped};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, qos, smol};
use policy_executor::lockstep_run::{self, GoalTopic, Io, Wires};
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
    let mut exec = Executor::new(params.clone(), loaded).with_frame_prefix(node.frame_prefix());

    let odom = node.subscription::<Odometry>("odom", qos::reliable(10))?;
    let goal = node.subscription::<PoseStamped>("goal_pose", qos::reliable(10))?;
    let bumper = node.subscription::<Bool>("bumper", qos::reliable(10))?;
    let ranges = policy_executor::lockstep_run::ring_subscriptions(node)?;
    let wires = Wires {
        cmd_vel: node.publisher::<Twist>("cmd_vel", qos::reliable(10))?,
        cmd_vel_stamped: if params.lockstep {
            Some(node.publisher::<TwistStamped>("cmd_vel_stamped", qos::reliable(10))?)
        } else {
            None
        },
        last_cmd: std::cell::Cell::new((0.0, 0.0)),
        status: node.publisher::<StringMsg>("executor/status", qos::transient_local(1))?,
        path: node.publisher::<Path>("executor/path", qos::reliable(1))?,
        frame: params.map_frame_id.clone(),
    };
    let sensed_map =
        node.publisher::<msgs::OccupancyGrid>("executor/sensed_map", qos::transient_local(1))?;
    if params.lockstep {
        wires.status.publish(StringMsg {
            data: exec.status().text(),
        })?;
        let io = Io {
            odom: &odom,
            bumper: &bumper,
            ranges: &ranges,
            sensed_map: &sensed_map,
        };
        let mut goals = GoalTopic::new(
            &goal,
            Duration::from_secs_f64(params.lockstep_goal_wait_s),
            node.shutdown().clone(),
            node.logger().clone(),
        );
        lockstep_run::run(node, &params, &mut exec, &wires, io, &mut goals).await?;
        wires.cmd_vel.publish(Twist::planar(0.0, 0.0))?;
        node.logger().info("shutting down");
        return Ok(());
    }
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
            Output::CmdVel(t) => wires.cmd_vel.publish(t),
            Output::Status(s) => wires.status.publish(s),
            Output::Path(p) => wires.path.publish(p),
            Output::SensedMap(m) => sensed_map.publish(m),
            // The loop logs the core's lines itself.
            Output::Log(_) => Ok(()),
        })
        .await?;
    Ok(())
}
