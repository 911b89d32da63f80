//! `sim` node: the DDS wrapper of the sim core (`lib.rs`). One loop of fixed physics steps,
//! paced to `real_time_factor` (0 = unpaced), with optional lockstep against the velocity
//! controller. Each simulated part has its own I/O module (topics, services) that the loop
//! calls after every step: [`base`] for the P3-DX base; the arm gets a module beside it.

mod arm_node;
mod base;
mod pacing;

use node_runtime::{NodeRuntime, smol};
use sim::World;

fn main() {
    let mut node = NodeRuntime::<sim::Params>::from_env("sim");
    let world = match World::from_params(node.params()) {
        Ok(w) => w,
        Err(e) => {
            // One line, as for a bad parameter: the node never runs half-configured.
            let e = match e {
                sim::SimError::Map(m) => format!("parameter 'map_file'/'map_ascii': {m}"),
                other => other.to_string(),
            };
            eprintln!("sim: error: {e}");
            std::process::exit(2);
        }
    };
    if let Err(e) = smol::block_on(run(&mut node, world)) {
        node.logger().error(&e);
        std::process::exit(1);
    }
}

async fn run(node: &mut NodeRuntime<sim::Params>, mut world: World) -> Result<(), String> {
    let p = node.params();
    let log = node.logger().clone();
    let shutdown = node.shutdown().clone();
    let base = base::BaseIo::new(node, &world)?;
    let mut arm = arm_node::start(node, msgs::Time::from_nanos(world.time_ns()))?;
    let mut pacer = pacing::Pacer::new(p.wall_time_per_step_s());
    let mut lockstep = pacing::Lockstep::new(&p);
    let dt_s = p.step_dt_s();
    log.info(format!(
        "started: {} Hz physics, real_time_factor {}{}, {} m x {} m arena",
        p.physics_rate_hz,
        p.real_time_factor,
        if p.lockstep {
            format!(", lockstep (delay {} periods)", p.lockstep_delay_periods)
        } else {
            String::new()
        },
        world.map().cols() as f64 * world.map().cell_size_m(),
        world.map().rows() as f64 * world.map().cell_size_m(),
    ));
    while !shutdown.is_requested() {
        lockstep.poll(&base, &mut world, &log)?;
        let events = world.step(dt_s);
        if events.wheel_states_due {
            lockstep.before_wheel_states();
        }
        base.publish_step(&world, events)?;
        if events.wheel_states_due {
            if base.serve_reset(&mut world, &log)? > 0
                && let Some(arm) = arm.as_mut()
            {
                arm.request_reset();
            }
            lockstep
                .after_wheel_states(&base, &mut world, &shutdown, &log)
                .await?;
        }
        if let Some(arm) = arm.as_mut() {
            arm.tick(msgs::Time::from_nanos(world.time_ns()), &shutdown)
                .await?;
        }
        pacer.after_step().await;
    }
    log.info(format!("shutting down at sim time {:.3} s", world.time_s()));
    Ok(())
}
