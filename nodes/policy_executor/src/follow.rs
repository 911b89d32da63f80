//! Does the robot follow `/cmd_vel`? (issue 15, finding 4.) A `kill -9` of
//! velocity_controller leaves `/odom` coming (odometry is alive) and the executor's
//! reliable writer of `/cmd_vel` matched to the dead reader until its lease runs out
//! (~50 s), so neither lost odometry nor the publication's matched count tells. What does
//! tell is the wheels: the sim's motor watchdog (`motor_watchdog_s`, 0.5 s) switches the
//! motors off when `/motor_cmd` stops, the robot coasts to rest within about a second
//! (mechanical time constant M/K_v = 0.2 s, seed 002 eq. 3.17), and `/odom`'s twist stays
//! at zero however hard the executor commands. [`FollowWatch`] sees that (no bumper
//! contact, a clear command, `/odom` at rest for [`FollowWatch::STALL_S`] of sim time) and
//! says `waiting: the robot does not follow /cmd_vel …`; once `/odom` moves again it says
//! so and the drive goes on (a respawned controller).

/// What the watch has to say after an `/odom`.
#[derive(Clone, Debug, PartialEq)]
pub enum Follow {
    /// Nothing changed.
    Same,
    /// The robot stopped following the command: the reason (for `waiting: …`).
    Stalled(String),
    /// It follows again.
    Follows,
}

/// Watches the command in force against `/odom`'s measured twist.
#[derive(Clone, Debug, Default)]
pub struct FollowWatch {
    /// Sim time [s] since when the robot has been at rest under a clear command.
    at_rest_since_s: Option<f64>,
    stalled: bool,
}

impl FollowWatch {
    /// How long [s sim] a clear command may go unanswered: the robot starts within a few
    /// time constants of 0.2 s, so 1.5 s is no slow start, and well within the issue's
    /// "the executor reports it".
    pub const STALL_S: f64 = 1.5;
    /// A command this fast is clear [m/s, rad/s] (the executor's legs are 0.1–0.5 m/s and
    /// its turns up to 1.5 rad/s; slower ones are the last centimetres of a leg).
    pub const CLEAR_V_MPS: f64 = 0.05;
    pub const CLEAR_W_RADPS: f64 = 0.2;
    /// At rest [m/s, rad/s]: a tenth of those.
    pub const REST_V_MPS: f64 = 0.005;
    pub const REST_W_RADPS: f64 = 0.02;

    pub fn new() -> FollowWatch {
        FollowWatch::default()
    }

    /// Whether the watch says the robot does not follow.
    pub fn stalled(&self) -> bool {
        self.stalled
    }

    /// Forget the past (no drive under way, or a new goal).
    pub fn reset(&mut self) {
        self.at_rest_since_s = None;
        self.stalled = false;
    }

    /// One `/odom` at sim time `now_s` with its measured twist `odom_vw` while the drive
    /// commands `cmd_vw` (the last `/cmd_vel` sent); `bumper` is the last `/bumper`.
    pub fn on_odom(
        &mut self,
        now_s: f64,
        cmd_vw: (f64, f64),
        odom_vw: (f64, f64),
        bumper: bool,
    ) -> Follow {
        let moving = odom_vw.0.abs() > Self::REST_V_MPS || odom_vw.1.abs() > Self::REST_W_RADPS;
        if moving {
            self.at_rest_since_s = None;
            if std::mem::take(&mut self.stalled) {
                return Follow::Follows;
            }
            return Follow::Same;
        }
        let clear = cmd_vw.0.abs() >= Self::CLEAR_V_MPS || cmd_vw.1.abs() >= Self::CLEAR_W_RADPS;
        if !clear || bumper {
            // A stop, the end of a leg, or pressed against an obstacle (recovery's case).
            self.at_rest_since_s = None;
            return Follow::Same;
        }
        let since = *self.at_rest_since_s.get_or_insert(now_s);
        if self.stalled || now_s - since < Self::STALL_S {
            return Follow::Same;
        }
        self.stalled = true;
        Follow::Stalled(format!(
            "the robot does not follow /cmd_vel: commanded {:.2} m/s, {:.2} rad/s for {:.1} s \
             and /odom says it is at rest (is velocity_controller running? the sim's motor \
             watchdog stops the motors without /motor_cmd); driving on when it moves",
            cmd_vw.0,
            cmd_vw.1,
            now_s - since
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `/odom` at 100 Hz from t0 for `secs` with the given command and twist.
    fn feed(
        w: &mut FollowWatch,
        t0: f64,
        secs: f64,
        cmd: (f64, f64),
        odom: (f64, f64),
    ) -> Vec<Follow> {
        let n = (secs * 100.0).round() as usize;
        (0..n)
            .map(|k| w.on_odom(t0 + k as f64 * 0.01, cmd, odom, false))
            .filter(|f| *f != Follow::Same)
            .collect()
    }

    #[test]
    fn a_clear_command_at_rest_for_stall_s_is_reported_once_and_motion_ends_it() {
        let mut w = FollowWatch::new();
        // Driving normally: nothing to say.
        assert!(feed(&mut w, 0.0, 5.0, (0.3, 0.0), (0.3, 0.0)).is_empty());
        // Controller gone: at rest under 0.3 m/s. 1.5 s of samples (t = 5.00 … 6.49)
        // stays just short; the sample at 6.50 s is the first 1.5 s after 5.00.
        assert!(feed(&mut w, 5.0, 1.5, (0.3, 0.0), (0.0, 0.0)).is_empty());
        let f = w.on_odom(6.5, (0.3, 0.0), (0.0, 0.0), false);
        assert!(
            matches!(&f, Follow::Stalled(why) if why.contains("0.30 m/s") && why.contains("velocity_controller")),
            "{f:?}"
        );
        assert!(w.stalled());
        // Said once, however long it lasts.
        assert!(feed(&mut w, 6.51, 10.0, (0.3, 0.0), (0.0, 0.0)).is_empty());
        // A respawned controller: it moves again.
        assert_eq!(
            w.on_odom(17.0, (0.3, 0.0), (0.05, 0.0), false),
            Follow::Follows
        );
        assert!(!w.stalled());
    }

    #[test]
    fn a_turn_in_place_counts_as_a_command_and_as_motion() {
        let mut w = FollowWatch::new();
        assert!(feed(&mut w, 0.0, 3.0, (0.0, 1.0), (0.0, 1.0)).is_empty());
        let got = feed(&mut w, 3.0, 2.0, (0.0, 1.0), (0.0, 0.0));
        assert_eq!(got.len(), 1, "{got:?}");
    }

    #[test]
    fn standing_still_slow_creeping_and_contacts_are_no_stall() {
        let mut w = FollowWatch::new();
        // Commanded stop, or the last centimetres of a leg (below the clear command).
        assert!(feed(&mut w, 0.0, 5.0, (0.0, 0.0), (0.0, 0.0)).is_empty());
        assert!(feed(&mut w, 5.0, 5.0, (0.04, 0.1), (0.0, 0.0)).is_empty());
        // Pressed against an obstacle: the bumper is recovery's business.
        for k in 0..500 {
            let f = w.on_odom(10.0 + k as f64 * 0.01, (0.3, 0.0), (0.0, 0.0), true);
            assert_eq!(f, Follow::Same);
        }
        // A slow start (time constant 0.2 s) is motion well before STALL_S.
        let mut v = 0.0;
        for k in 0..300 {
            let f = w.on_odom(20.0 + k as f64 * 0.01, (0.3, 0.0), (v, 0.0), false);
            assert_eq!(f, Follow::Same);
            v += (0.3 - v) * 0.05;
        }
    }

    #[test]
    fn reset_forgets_a_stall() {
        let mut w = FollowWatch::new();
        assert_eq!(feed(&mut w, 0.0, 2.0, (0.3, 0.0), (0.0, 0.0)).len(), 1);
        w.reset();
        assert!(!w.stalled());
        assert!(feed(&mut w, 2.0, 1.0, (0.3, 0.0), (0.0, 0.0)).is_empty());
    }
}
