//! `sonar` node: `/sonar/echo` (16 round-trip times) → `/sonar/range_00` … `_15`
//! (sensor_msgs/Range, stamped with the firing time the sim puts in the echo, or else
//! with the node clock: sim time under `use_sim_time`), and the
//! ring geometry once on `/tf_static`. All logic is in the `sonar` crate's core.

use msgs::{Float64MultiArray, Range, TfMessage};
use node_runtime::futures::{FutureExt, select};
use node_runtime::{NodeRuntime, Pub, qos, smol};
use sonar::{SONAR_COUNT, SonarDriver};

fn main() {
    let mut node = NodeRuntime::<sonar::Params>::from_env("sonar");
    if let Err(e) = smol::block_on(run(&mut node)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<sonar::Params>) -> Result<(), String> {
    let mut driver = SonarDriver::new(node.params()).map_err(|e| e.to_string())?;
    let echo = node.subscription::<Float64MultiArray>("sonar/echo", qos::sensor_data())?;
    let ranges: Vec<Pub<Range>> = (0..SONAR_COUNT)
        // Relative names, so a namespace (`__ns:=/robot1`) moves them with the node.
        .map(|i| {
            node.publisher(
                sonar::range_topic(i).trim_start_matches('/'),
                qos::sensor_data(),
            )
        })
        .collect::<Result<_, _>>()?;
    let tf_static = node.publisher::<TfMessage>("/tf_static", qos::tf_static())?;
    let (clock, log, shutdown) = (
        node.clock().clone(),
        node.logger().clone(),
        node.shutdown().clone(),
    );
    let updates = node.param_updates();
    if !node.wait_for_clock() {
        return Ok(());
    }
    tf_static.publish(sonar::tf_static(
        &driver.params().base_frame_id,
        clock.now(),
    ))?;
    log.info(format!(
        "started: {} Range topics, filter {:?}, on {}",
        ranges.len(),
        driver.params().filter,
        echo.topic()
    ));
    // The last firing time processed: a firing the sim sends again (it holds sim time at
    // its start until the loop closes) is one measurement, not several.
    let mut last_fired: Option<msgs::Time> = None;
    loop {
        select! {
            m = echo.recv().fuse() => {
                let m = m?;
                let fired = sonar::echo_stamp(&m);
                if fired.is_some() && fired <= last_fired {
                    continue;
                }
                last_fired = fired.or(last_fired);
                match driver.process(&m.data) {
                    Ok(r) => {
                        // Stamped with the firing time when the echo carries it (sim time),
                        // else with the node clock.
                        let stamp = fired.unwrap_or_else(|| clock.now());
                        for (publisher, msg) in ranges.iter().zip(driver.range_msgs(&r, stamp)) {
                            publisher.publish(msg)?;
                        }
                    }
                    Err(e) => log.warn(e),
                }
            }
            p = updates.recv().fuse() => {
                let Ok(p) = p else { continue };
                let frame_changed = p.base_frame_id != driver.params().base_frame_id;
                driver = SonarDriver::new(p).map_err(|e| e.to_string())?;
                if frame_changed {
                    tf_static.publish(sonar::tf_static(&driver.params().base_frame_id, clock.now()))?;
                }
                log.info("parameters updated: filter history cleared");
            }
            () = shutdown.wait().fuse() => break,
        }
    }
    log.info("shutting down");
    Ok(())
}
