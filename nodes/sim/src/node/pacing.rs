//! Wall-clock pacing of the physics steps, and lockstep with the velocity controller.

use std::time::{Duration, Instant};

use msgs::Float64MultiArray;
use node_runtime::{Logger, Shutdown, WireError, smol};
use sim::{Due, LockstepQueue, World};

use crate::base::{BaseIo, apply_motor_command};

/// Sleep only when this far ahead of schedule: finer sleeps cost more than they pace.
const MIN_SLEEP: Duration = Duration::from_millis(1);
/// Further behind than this (a stalled machine, lockstep waits), the schedule restarts
/// instead of bursting to catch up.
const MAX_LAG: Duration = Duration::from_millis(100);

/// Keeps step k at `start + k · wall_per_step` (nothing when unpaced).
pub struct Pacer {
    wall_per_step: Option<Duration>,
    start: Instant,
    steps: u32,
}

impl Pacer {
    /// `wall_per_step_s` from [`sim::Params::wall_time_per_step_s`].
    pub fn new(wall_per_step_s: Option<f64>) -> Pacer {
        Pacer {
            wall_per_step: wall_per_step_s.map(Duration::from_secs_f64),
            start: Instant::now(),
            steps: 0,
        }
    }

    /// Called after every physics step: sleeps until the next step is due.
    pub async fn after_step(&mut self) {
        let Some(per_step) = self.wall_per_step else {
            return;
        };
        self.steps += 1;
        let due = self.start + per_step * self.steps;
        let now = Instant::now();
        if due > now + MIN_SLEEP {
            smol::Timer::at(due).await;
        } else if now > due + MAX_LAG {
            self.start = now;
            self.steps = 0;
        }
    }
}

/// Motor commands in lockstep ([`LockstepQueue`] decides which answer is due); without
/// lockstep every command is applied as it arrives.
pub struct Lockstep {
    enabled: bool,
    timeout: Duration,
    queue: LockstepQueue<Float64MultiArray>,
    ever_answered: bool,
    /// Stamp of the newest stamped answer received ([`velocity_controller::answered_stamp`]):
    /// an answer stamped at or before it is the same answer sent again, dropped.
    newest_answer: Option<msgs::Time>,
    missed_in_a_row: u64,
    /// Start hold (`lockstep_start_timeout_s`): its length, and when it began.
    start_hold: Duration,
    hold_began: Option<Instant>,
    /// The hold was logged (once).
    hold_logged: bool,
}

/// While the sim waits for an answer, the period's topics go out again this often: a node
/// that joined after the first send (the start hold), or a best-effort `/sonar/echo` lost on
/// a busy machine, gets them. Every node downstream knows a period it has seen by its stamp
/// and answers it again instead of twice (odometry, sonar ranges, executor, controller).
const RESEND: Duration = Duration::from_millis(200);
/// While the sim waits for an answer, `/sim/set_pose` calls are served this often [wall]:
/// the pose is set at the period waited on (the sim serves calls once per period otherwise,
/// and a lockstep wait can last until the caller answers).
const SERVE_POLL: Duration = Duration::from_millis(10);

impl Lockstep {
    /// From the `lockstep`, `lockstep_timeout_s` and `lockstep_delay_periods` parameters.
    pub fn new(p: &sim::Params) -> Lockstep {
        Lockstep {
            enabled: p.lockstep,
            timeout: Duration::from_secs_f64(p.lockstep_timeout_s),
            queue: LockstepQueue::new(p.lockstep_delay_periods),
            ever_answered: false,
            newest_answer: None,
            missed_in_a_row: 0,
            start_hold: Duration::from_secs_f64(if p.lockstep {
                p.lockstep_start_timeout_s
            } else {
                0.0
            }),
            hold_began: None,
            hold_logged: false,
        }
    }

    /// Every physics step: takes the commands that arrived; applies them at once without
    /// lockstep, queues them with it.
    pub fn poll(&mut self, io: &BaseIo, world: &mut World, log: &Logger) -> Result<(), WireError> {
        for m in io.take_motor_commands()? {
            if self.enabled {
                self.receive(m);
            } else {
                apply_motor_command(world, &m, log);
            }
        }
        Ok(())
    }

    /// Queues an answer, unless it is one already received sent again. The start hold sends
    /// its period several times, and every node of the chain answers each copy that reaches
    /// it after its first answer (a node that joined late must get one): those repeats may
    /// come at any time later, on a busy machine after the next period went out, and
    /// counted there they would shift every later period by one. The controller stamps each
    /// answer with the period it answers, so a repeat is known exactly.
    fn receive(&mut self, m: Float64MultiArray) {
        if let Some(t) = velocity_controller::answered_stamp(&m) {
            if self.newest_answer.is_some_and(|n| t <= n) {
                return;
            }
            self.newest_answer = Some(t);
        }
        self.queue.receive(m);
    }

    /// Before a `/wheel_states` goes out.
    pub fn before_wheel_states(&mut self) {
        if self.enabled {
            self.queue.publishing();
        }
    }

    /// Bumper before `/wheel_states` (lockstep): the `/bumper` of a period then reaches the
    /// executor before that period's `/odom` can (the odom goes through odometry), so the
    /// executor decides at each `/odom` on exactly the bumper readings up to it.
    pub fn bumper_first(&self) -> bool {
        self.enabled
    }

    /// True while the start hold lasts: no answer ever yet, and less than
    /// `lockstep_start_timeout_s` since the hold began.
    fn holding(&mut self) -> bool {
        if self.ever_answered || self.start_hold.is_zero() {
            return false;
        }
        let began = *self.hold_began.get_or_insert_with(Instant::now);
        began.elapsed() < self.start_hold
    }

    /// After a `/wheel_states`: applies the answers now due, waiting up to the timeout
    /// (wall) for each, calling `resend(world, false)` every 0.2 s (wall) and serving
    /// `/sim/set_pose` every 10 ms meanwhile (in the start hold too). A
    /// missing answer is given up on with one warning per streak (before the first answer
    /// ever, one note that the sim waits for a controller). Before the first answer ever the
    /// start hold (if set) keeps sim time where it is and calls `resend(world, true)` (with
    /// `/bumper`) every 0.2 s until an answer comes or the hold ends.
    pub async fn after_wheel_states(
        &mut self,
        io: &BaseIo,
        world: &mut World,
        shutdown: &Shutdown,
        log: &Logger,
        resend: impl Fn(&World, bool) -> Result<(), WireError>,
    ) -> Result<(), WireError> {
        if !self.enabled {
            return Ok(());
        }
        let began = Instant::now();
        let mut last_resend = began;
        loop {
            match self.queue.next_due() {
                Due::Ready => return Ok(()),
                Due::Apply(m) => {
                    apply_motor_command(world, &m, log);
                    let held = !self.ever_answered && self.hold_began.is_some();
                    self.answered(world.time_s(), log);
                    if held && velocity_controller::answered_stamp(&m).is_none() {
                        // An answer without a stamp (not our controller): its repeats
                        // cannot be told from the next period's answer; those sent within
                        // moments of the first one are dropped here at least.
                        let until = Instant::now() + RESEND / 2;
                        while let Some(left) = until.checked_duration_since(Instant::now()) {
                            if io.next_motor_command(left, shutdown).await?.is_none() {
                                break;
                            }
                        }
                    }
                }
                Due::Wait if self.holding() => {
                    if !self.hold_logged {
                        self.hold_logged = true;
                        log.info(format!(
                            "lockstep: holding sim time at {:.3} s until the loop answers (up to {:.1} s wall)",
                            world.time_s(),
                            self.start_hold.as_secs_f64()
                        ));
                    }
                    match io.next_motor_command(SERVE_POLL, shutdown).await? {
                        Some(m) => self.receive(m),
                        None if shutdown.is_requested() => return Ok(()),
                        None => {
                            io.serve_set_pose(world, log)?;
                            if last_resend.elapsed() >= RESEND {
                                resend(world, true)?;
                                last_resend = Instant::now();
                            }
                        }
                    }
                }
                Due::Wait => {
                    let left = self.timeout.saturating_sub(began.elapsed());
                    match io
                        .next_motor_command(left.min(SERVE_POLL), shutdown)
                        .await?
                    {
                        Some(m) => self.receive(m),
                        None if shutdown.is_requested() => return Ok(()),
                        None if began.elapsed() >= self.timeout => {
                            self.queue.give_up();
                            self.missed(world.time_s(), log);
                            return Ok(());
                        }
                        None => {
                            // A node that answers only once the robot is where it asked
                            // (an online learner starting an episode) gets its pose at this
                            // period's sim time, whatever the machine's speed.
                            io.serve_set_pose(world, log)?;
                            // Not `/bumper` after the start: it is reliable, matched by then
                            // (the executor waits for the held period's), and an executor
                            // would take a contact reading sent again as a new contact.
                            if last_resend.elapsed() >= RESEND {
                                resend(world, false)?;
                                last_resend = Instant::now();
                            }
                        }
                    }
                }
            }
        }
    }

    fn answered(&mut self, sim_time_s: f64, log: &Logger) {
        if !self.ever_answered {
            log.info(format!(
                "lockstep: velocity controller answered at sim time {sim_time_s:.3} s"
            ));
        } else if self.missed_in_a_row > 0 {
            log.info(format!(
                "lockstep: answers back after {} missed control periods",
                self.missed_in_a_row
            ));
        }
        self.ever_answered = true;
        self.missed_in_a_row = 0;
    }

    fn missed(&mut self, sim_time_s: f64, log: &Logger) {
        self.missed_in_a_row += 1;
        if self.missed_in_a_row > 1 {
            return;
        }
        let t = self.timeout.as_secs_f64();
        if self.ever_answered {
            log.warn(format!(
                "lockstep: no /motor_cmd within {t:.3} s (wall) of /wheel_states at sim time {sim_time_s:.3} s: stepping on without it"
            ));
        } else {
            log.info(format!(
                "lockstep: waiting up to {t:.3} s (wall) per control period for a /motor_cmd (no velocity_controller yet)"
            ));
        }
    }
}
