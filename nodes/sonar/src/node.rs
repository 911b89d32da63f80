//! The `sonar` node as a [`NodeCore`]: `/sonar/echo` → the 16 `/sonar/range_NN`, the ring
//! on `/tf_static` at start and when `base_frame_id` changes. The DDS binary
//! (`main.rs`) and the in-process runner both call [`SonarNode::on`].

use msgs::{Float64MultiArray, Range, TfMessage, Time};
use pioneer_node::{Log, NodeCore};

use crate::{Params, SONAR_COUNT, SonarDriver, SonarError, echo_stamp, tf_static};

/// What comes into the sonar node.
#[derive(Clone, Debug)]
pub enum Input {
    /// A `/sonar/echo`.
    Echo(Float64MultiArray),
    /// New parameters (`ros2 param set`, validated): the filter history restarts.
    Params(Params),
}

/// What goes out of the sonar node.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// `/sonar/range_NN` of transducer `.0` (0–15).
    Range(usize, Range),
    /// `/tf_static`: the ring in `base_frame_id`.
    TfStatic(TfMessage),
    /// A log line.
    Log(Log),
}

/// The sonar node's core: the driver and the last firing it turned into ranges.
#[derive(Clone, Debug)]
pub struct SonarNode {
    driver: SonarDriver,
    /// The last firing time processed and its ranges: a firing the sim sends again (it
    /// holds sim time at its start until the loop closes) is one measurement, not several
    /// (the median filter takes it once), and its ranges go out again, as odometry sends
    /// the same `/odom` for a period sent again: a reader that matched the best-effort
    /// range topics after the first copy (a lockstep executor that started late) still
    /// gets the firing it waits for.
    last_fired: Option<(Time, Vec<Range>)>,
}

impl SonarNode {
    /// A node with validated `params`.
    pub fn new(params: Params) -> Result<SonarNode, SonarError> {
        Ok(SonarNode {
            driver: SonarDriver::new(params)?,
            last_fired: None,
        })
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        self.driver.params()
    }

    fn tf(&self, now: Time) -> Output {
        Output::TfStatic(tf_static(&self.params().base_frame_id, now))
    }
}

pioneer_node::log_variant!(Output);

impl NodeCore for SonarNode {
    type Input = Input;
    type Output = Output;
    type Error = SonarError;

    fn start(&mut self, now: Time) -> Result<Vec<Output>, SonarError> {
        Ok(vec![self.tf(now)])
    }

    /// An echo → its 16 ranges, stamped with the firing time the echo carries (sim time),
    /// else with `now`; the same firing again → the same ranges again; an older one →
    /// nothing; a malformed echo → a warning.
    fn on(&mut self, input: Input, now: Time) -> Result<Vec<Output>, SonarError> {
        match input {
            Input::Echo(m) => {
                let fired = echo_stamp(&m);
                let last = self.last_fired.as_ref().map(|(t, _)| *t);
                if let Some(t) = fired
                    && last.is_some_and(|last| t <= last)
                {
                    // The same firing again: its ranges again; an older one: nothing.
                    return Ok(match &self.last_fired {
                        Some((last, ranges)) if *last == t => ranges_out(ranges.clone()),
                        _ => Vec::new(),
                    });
                }
                Ok(match self.driver.process(&m.data) {
                    Ok(r) => {
                        let msgs = self.driver.range_msgs(&r, fired.unwrap_or(now));
                        debug_assert_eq!(msgs.len(), SONAR_COUNT);
                        if let Some(t) = fired {
                            self.last_fired = Some((t, msgs.clone()));
                        }
                        ranges_out(msgs)
                    }
                    Err(e) => vec![Output::Log(Log::Warn(e.to_string()))],
                })
            }
            Input::Params(p) => {
                let frame_changed = p.base_frame_id != self.params().base_frame_id;
                self.driver = SonarDriver::new(p)?;
                let mut out = Vec::new();
                if frame_changed {
                    out.push(self.tf(now));
                }
                out.push(Output::Log(Log::Info(
                    "parameters updated: filter history cleared".into(),
                )));
                Ok(out)
            }
        }
    }
}

/// The 16 `/sonar/range_NN` of one firing.
fn ranges_out(msgs: Vec<Range>) -> Vec<Output> {
    msgs.into_iter()
        .enumerate()
        .map(|(i, m)| Output::Range(i, m))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo_msg;

    fn ranges(out: &[Output]) -> Vec<(usize, f32, Time)> {
        out.iter()
            .filter_map(|o| match o {
                Output::Range(i, r) => Some((*i, r.range, r.header.stamp)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn an_echo_gives_sixteen_ranges_at_its_firing_time_and_a_repeat_gives_them_again_filtered_once()
    {
        // A median over 5 readings, so a repeat taken twice would show (below).
        let mut n = SonarNode::new(Params {
            median_window: 5,
            ..Params::default()
        })
        .unwrap();
        let fired = Time::from_secs_f64(2.5);
        let echo = echo_msg(vec![0.01; SONAR_COUNT], fired);
        let out = n
            .on(Input::Echo(echo.clone()), Time::from_secs_f64(9.0))
            .unwrap();
        let r = ranges(&out);
        assert_eq!(r.len(), SONAR_COUNT);
        assert!(
            r.iter()
                .enumerate()
                .all(|(k, (i, _, t))| k == *i && *t == fired)
        );
        // 0.01 s round trip at 343 m/s: 1.715 m.
        assert!((r[0].1 - 1.715).abs() < 1e-3, "{}", r[0].1);
        // The same firing again (the sim's lockstep hold): the same ranges, and the
        // median filter took it once: a later firing with a new reading is its median with
        // the first reading alone.
        let again = n.on(Input::Echo(echo), Time::from_secs_f64(9.1)).unwrap();
        assert_eq!(again, out);
        let next = echo_msg(vec![0.02; SONAR_COUNT], Time::from_secs_f64(2.54));
        let r2 = ranges(&n.on(Input::Echo(next), Time::from_secs_f64(9.2)).unwrap());
        // Median (lower) of [1.715, 3.43]: 1.715; had the repeat been taken, still 1.715,
        // so check the third: [1.715, 3.43, 3.43] → 3.43, with the repeat [1.715 ×2, 3.43,
        // 3.43] → 1.715.
        assert!((r2[0].1 - 1.715).abs() < 1e-3, "{}", r2[0].1);
        let third = echo_msg(vec![0.02; SONAR_COUNT], Time::from_secs_f64(2.58));
        let r3 = ranges(&n.on(Input::Echo(third), Time::from_secs_f64(9.3)).unwrap());
        assert!((r3[0].1 - 3.43).abs() < 1e-3, "{}", r3[0].1);
        // An older firing than the last: nothing.
        let old = echo_msg(vec![0.01; SONAR_COUNT], fired);
        assert!(
            n.on(Input::Echo(old), Time::from_secs_f64(9.4))
                .unwrap()
                .is_empty()
        );
    }

    #[test]
    fn a_malformed_echo_is_a_warning_and_the_next_good_one_is_read() {
        let mut n = SonarNode::new(Params::default()).unwrap();
        let bad = echo_msg(vec![0.01; 3], Time::from_secs_f64(1.0));
        let out = n.on(Input::Echo(bad), Time::from_nanos(0)).unwrap();
        assert!(matches!(&out[..], [Output::Log(Log::Warn(w))] if w.contains("3 echo times")));
        let good = echo_msg(vec![0.01; SONAR_COUNT], Time::from_secs_f64(1.1));
        assert_eq!(
            ranges(&n.on(Input::Echo(good), Time::from_nanos(0)).unwrap()).len(),
            SONAR_COUNT
        );
    }

    #[test]
    fn the_ring_goes_out_at_start_and_again_only_when_its_frame_changes() {
        let mut n = SonarNode::new(Params::default()).unwrap();
        let now = Time::from_secs_f64(1.0);
        let start = n.start(now).unwrap();
        assert!(matches!(&start[..], [Output::TfStatic(t)] if t.transforms.len() == SONAR_COUNT));
        let same = n.on(Input::Params(Params::default()), now).unwrap();
        assert!(!same.iter().any(|o| matches!(o, Output::TfStatic(_))));
        let moved = Params {
            base_frame_id: "robot_base".into(),
            ..Params::default()
        };
        let out = n.on(Input::Params(moved), now).unwrap();
        assert!(
            matches!(&out[0], Output::TfStatic(t) if t.transforms[0].header.frame_id == "robot_base")
        );
    }
}
