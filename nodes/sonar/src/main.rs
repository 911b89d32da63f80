//! `sonar` node: `/sonar/echo` (16 round-trip times) → `/sonar/range_00` … `_15`
//! (sensor_msgs/Range, stamped with the firing time the sim puts in the echo, or else
//! with the node clock: sim time under `use_sim_time`), and the
//! ring geometry once on `/tf_static`. All logic is in the core ([`SonarNode`]); this
//! wires it to its topics and runs it in the runtime's one loop.

use msgs::{Float64MultiArray, Range, TfMessage};
use node_runtime::{CoreLoop, LoopError, NodeRuntime, Pub, qos, smol};
use sonar::node::{Input, Output, SonarNode};
use sonar::{SONAR_COUNT, range_topic};

fn main() {
    let mut node = NodeRuntime::<sonar::Params>::from_env("sonar");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<sonar::Params>) -> Result<(), LoopError> {
    let mut core = SonarNode::new(node.params()).map_err(LoopError::core)?;
    let echo = node.subscription::<Float64MultiArray>("sonar/echo", qos::sensor_data())?;
    let ranges: Vec<Pub<Range>> = (0..SONAR_COUNT)
        // Relative names, so a namespace (`__ns:=/robot1`) moves them with the node.
        .map(|i| node.publisher(range_topic(i).trim_start_matches('/'), qos::sensor_data()))
        .collect::<Result<_, _>>()?;
    let tf_static = node.publisher::<TfMessage>("/tf_static", qos::tf_static())?;
    let updates = node.param_updates();
    // The ring's stamp is the node clock's: under use_sim_time, the first /clock.
    if !node.wait_for_clock() {
        return Ok(());
    }
    let log = node.logger().clone();
    log.info(format!(
        "started: {} Range topics, filter {:?}, on {}",
        ranges.len(),
        core.params().filter,
        echo.topic()
    ));
    let mut wiring = CoreLoop::new(node);
    wiring
        .input(&echo, Input::Echo)
        .param_updates(updates, Input::Params);
    wiring
        .run(&mut core, |out| match out {
            Output::Range(i, m) => ranges[i].publish(m),
            Output::TfStatic(t) => tf_static.publish(t),
            // The loop logs the core's lines itself.
            Output::Log(_) => Ok(()),
        })
        .await?;
    Ok(())
}
