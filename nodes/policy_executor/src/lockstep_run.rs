//! The executor's DDS wiring with `lockstep: true`: the topics of
//! [`crate::lockstep_node::LockstepNode`] (the decisions and their waits, module doc there)
//! wired into the runtime's one loop, [`CoreLoop`]. The node's goals come from
//! `/goal_pose` ([`run_node`]); an online learner wires its own source
//! (`q_trainer::online_task3`).

use std::time::Duration;

use msgs::{Bool, OccupancyGrid, Odometry, Path, PoseStamped, Range, StringMsg};
use msgs::{Twist, TwistStamped};
use node_runtime::{CoreLoop, LoopError, NodeRuntimeCore, Pub, Sub, WireError, qos};

use crate::executor::Executor;
use crate::lockstep_node::{
    GoalTopic, Goals, LockstepInput, LockstepNode, LockstepOutput, LockstepTopics, Waits,
};
use crate::node::Output;
use crate::params::Params;

/// The ring's 16 `/sonar/range_NN` subscriptions (sensor-data QoS, as the sonar node
/// publishes them), transducer by transducer.
pub fn ring_subscriptions(node: &mut NodeRuntimeCore) -> Result<Vec<Sub<Range>>, WireError> {
    (0..sonar::SONAR_COUNT)
        .map(|i| {
            node.subscription::<Range>(
                sonar::range_topic(i).trim_start_matches('/'),
                node_runtime::qos::sensor_data(),
            )
        })
        .collect()
}

/// The lockstep executor's subscriptions and publishers.
pub struct LockstepWires {
    pub odom: Sub<Odometry>,
    pub bumper: Sub<Bool>,
    pub ranges: Vec<Sub<Range>>,
    pub cmd_vel: Pub<Twist>,
    /// `/cmd_vel_stamped`: one answer per `/odom` decided on.
    pub cmd_vel_stamped: Pub<TwistStamped>,
    pub status: Pub<StringMsg>,
    pub path: Pub<Path>,
    pub sensed_map: Pub<OccupancyGrid>,
}

impl LockstepWires {
    /// `/odom`, `/bumper` and the ring in; `/cmd_vel`, `/cmd_vel_stamped` and the
    /// executor's status, path and sensed map out (QoS as policy_executor's, DESIGN.md).
    pub fn new(node: &mut NodeRuntimeCore) -> Result<LockstepWires, WireError> {
        Ok(LockstepWires {
            odom: node.subscription("odom", qos::reliable(10))?,
            bumper: node.subscription("bumper", qos::reliable(10))?,
            ranges: ring_subscriptions(node)?,
            cmd_vel: node.publisher("cmd_vel", qos::reliable(10))?,
            cmd_vel_stamped: node.publisher("cmd_vel_stamped", qos::reliable(10))?,
            status: node.publisher("executor/status", qos::transient_local(1))?,
            path: node.publisher("executor/path", qos::reliable(1))?,
            sensed_map: node.publisher("executor/sensed_map", qos::transient_local(1))?,
        })
    }

    /// The names of the core's inputs, as resolved.
    pub fn topics(&self) -> LockstepTopics {
        LockstepTopics {
            odom: self.odom.topic().to_owned(),
            bumper: self.bumper.topic().to_owned(),
        }
    }

    /// Wires `/bumper`, `/odom` and the ring into `wiring`. What waits on `/bumper` is
    /// taken before an `/odom` (the sim publishes a period's `/bumper` before its wheel
    /// states), and so is what waits on the subscriptions the caller wired first before
    /// this (the node's `/goal_pose`).
    pub fn wire<'a, G: Goals + 'a>(&'a self, wiring: &mut CoreLoop<'a, LockstepNode<G>>)
    where
        G::Output: node_runtime::Output,
    {
        wiring
            .input_first(&self.bumper, |b| LockstepInput::Bumper(b.data))
            .input(&self.odom, |o| LockstepInput::Odom(Box::new(o)));
        for (i, r) in self.ranges.iter().enumerate() {
            wiring.input(r, move |m| LockstepInput::Range(i, m));
        }
    }

    /// Publishes one of the core's outputs (its source's own go out through the source's
    /// wiring, log lines through the loop).
    pub fn publish<G>(&self, o: LockstepOutput<G>) -> Result<(), WireError> {
        match o {
            LockstepOutput::Answer(a) => self.cmd_vel_stamped.publish(a),
            LockstepOutput::Exec(Output::CmdVel(t)) => self.cmd_vel.publish(t),
            LockstepOutput::Exec(Output::Status(s)) => self.status.publish(s),
            LockstepOutput::Exec(Output::Path(p)) => self.path.publish(p),
            LockstepOutput::Exec(Output::SensedMap(m)) => self.sensed_map.publish(m),
            LockstepOutput::Exec(Output::Log(_)) | LockstepOutput::Goals(_) => Ok(()),
        }
    }
}

/// The node with `lockstep: true`: `exec` driven to the goals of `/goal_pose`, until
/// shutdown.
pub async fn run_node(
    node: &mut NodeRuntimeCore,
    p: &Params,
    exec: Executor,
) -> Result<(), LoopError> {
    let goal = node.subscription::<PoseStamped>("goal_pose", qos::reliable(10))?;
    let wires = LockstepWires::new(node)?;
    let mut core = LockstepNode::new(
        exec,
        GoalTopic::new(Duration::from_secs_f64(p.lockstep_goal_wait_s)),
        p.lockstep_sonar_rate_hz,
        Waits::of(p),
        &p.map_frame_id,
        wires.topics(),
        pioneer_node::system_wall_clock(),
    );
    let mut wiring = CoreLoop::new(node);
    wiring.input_first(&goal, LockstepInput::Goals);
    wires.wire(&mut wiring);
    wiring.run(&mut core, |o| wires.publish(o)).await
}
