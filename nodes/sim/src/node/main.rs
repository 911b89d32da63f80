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
    let arm = arm_node::load(&node.params()).unwrap_or_else(|e| refuse(e.to_string()));
    if let Err(e) = smol::block_on(run(&mut node, world, arm)) {
        node.logger().error(e.to_string());
        std::process::exit(1);
    }
}

/// Why the running sim ends: the DDS stack failed, or the arm could not start.
#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error(transparent)]
    Wire(#[from] node_runtime::WireError),
    #[error(transparent)]
    Arm(#[from] arm_node::ArmStartError),
}

async fn run(
    node: &mut NodeRuntime<sim::Params>,
    mut world: World,
    arm_params: Option<arm::ArmParams>,
) -> Result<(), RunError> {
    let p = node.params();
    let log = node.logger().clone();
    let shutdown = node.shutdown().clone();
    let base = base::BaseIo::new(node, &world)?;
    let mut arm = arm_node::start(node, arm_params, msgs::Time::from_nanos(world.time_ns()))?;
    let mut pacer = pacing::Pacer::new(p.wall_time_per_step_s());
    // `real_time_factor` is the one key applied while running (the rest are read-only).
    let updates = node.param_updates();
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
            // Once per control period, not per physics step: a new pacing from here on.
            if let Ok(newer) = updates.try_recv() {
                pacer = pacing::Pacer::new(newer.wall_time_per_step_s());
                log.info(format!(
                    "real_time_factor {} from sim time {:.3} s",
                    newer.real_time_factor,
                    world.time_s()
                ));
            }
        }
        base.publish_step(&world, events, lockstep.bumper_first())?;
        if events.wheel_states_due {
            if base.serve_reset(&mut world, &log)? > 0
                && let Some(arm) = arm.as_mut()
            {
                arm.request_reset();
            }
            base.serve_set_pose(&mut world, &log)?;
            let resend = |w: &World, bumper: bool| base.resend_step(w, events, bumper);
            lockstep
                .after_wheel_states(&base, &mut world, &shutdown, &log, resend)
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
