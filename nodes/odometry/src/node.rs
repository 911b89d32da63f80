//! The `odometry` node as a [`NodeCore`]: `/wheel_states` → `/odom` (and `/tf`), the
//! `~/reset` and `~/set_pose` services, parameter updates. The DDS binary (`main.rs`) and
//! the in-process runner both call [`OdomNode::on`].

use msgs::{JointState, Odometry, SetMapRequest, SetMapResponse, TfMessage, Time, TriggerResponse};
use pioneer_node::{Log, NodeCore};

use crate::{DiffDriveOdometry, OdomError, OdometryNode, Params, pose_from_set_pose};

/// What comes into the odometry node.
#[derive(Clone, Debug)]
pub enum Input {
    /// A `/wheel_states`.
    WheelStates(JointState),
    /// A `~/reset` call (std_srvs/Trigger).
    Reset,
    /// A `~/set_pose` call (nav_msgs/srv/SetMap, the pose alone; boxed: a map's header
    /// makes it the largest input by far).
    SetPose(Box<SetMapRequest>),
    /// New parameters (`ros2 param set`, validated): the estimate restarts at the origin.
    Params(Params),
}

/// What goes out of the odometry node.
#[derive(Clone, Debug, PartialEq)]
pub enum Output {
    /// `/odom` (boxed: its two covariances make it the largest output by far).
    Odom(Box<Odometry>),
    /// `/tf` (`odom` → `base_link`), when `enable_odom_tf`.
    Tf(TfMessage),
    /// The response to `~/reset`.
    Reset(TriggerResponse),
    /// The response to `~/set_pose`.
    SetPose(SetMapResponse),
    /// A log line.
    Log(Log),
}

impl Output {
    /// The `~/reset` response, if this is it (for the loop's service wiring).
    pub fn reset_response(&self) -> Option<TriggerResponse> {
        match self {
            Output::Reset(r) => Some(r.clone()),
            _ => None,
        }
    }

    /// The `~/set_pose` response, if this is it.
    pub fn set_pose_response(&self) -> Option<SetMapResponse> {
        match self {
            Output::SetPose(r) => Some(*r),
            _ => None,
        }
    }
}

/// The odometry node's core: the estimate ([`OdometryNode`]) and what the node keeps
/// about its input stream.
#[derive(Clone, Debug)]
pub struct OdomNode {
    core: OdometryNode,
    /// The node's `frame_prefix` (a set-pose request's frame is compared with the
    /// prefixed `odom_frame_id`).
    frame_prefix: String,
    /// The last `/odom` and the `/wheel_states` stamp it came from: the same period sent
    /// again (the sim's lockstep start hold, for nodes that joined late) is no new
    /// measurement: the same `/odom` goes out again, not integrated twice.
    last: Option<(Time, Odometry)>,
    /// The resolved names of `~/reset` and `~/set_pose`, for the log lines.
    services: [String; 2],
    /// The last refusal logged (its text: a NaN reading is not equal to itself), so a
    /// stream of identical bad inputs gives one line.
    last_error: Option<String>,
}

impl OdomNode {
    /// A node with validated `params`, at the origin of `odom`; `frame_prefix` is the
    /// node's (empty by default).
    pub fn new(params: Params, frame_prefix: &str) -> Result<OdomNode, OdomError> {
        Ok(OdomNode {
            core: OdometryNode::new(params)?,
            frame_prefix: frame_prefix.to_owned(),
            last: None,
            last_error: None,
            services: ["~/reset".into(), "~/set_pose".into()],
        })
    }

    /// The node's `~/reset` and `~/set_pose` as resolved (`/odometry/reset`), for its log
    /// lines.
    pub fn with_service_names(mut self, reset: &str, set_pose: &str) -> OdomNode {
        self.services = [reset.to_owned(), set_pose.to_owned()];
        self
    }

    /// The parameters in use.
    pub fn params(&self) -> &Params {
        self.core.params()
    }

    /// The estimate.
    pub fn estimate(&self) -> &DiffDriveOdometry {
        self.core.odometry()
    }

    fn on_wheel_states(&mut self, m: &JointState) -> Vec<Output> {
        if let Some((_, o)) = self.last.as_ref().filter(|(s, _)| *s == m.header.stamp) {
            return vec![Output::Odom(Box::new(o.clone()))];
        }
        match self.core.on_wheel_states(m) {
            Ok((o, tf)) => {
                self.last_error = None;
                self.last = Some((m.header.stamp, o.clone()));
                std::iter::once(Output::Odom(Box::new(o)))
                    .chain(tf.map(Output::Tf))
                    .collect()
            }
            Err(e) => {
                let e = e.to_string();
                if self.last_error.as_ref() == Some(&e) {
                    return Vec::new();
                }
                let line = Log::Warn(format!("/wheel_states refused: {e}"));
                self.last_error = Some(e);
                vec![Output::Log(line)]
            }
        }
    }

    /// Forgets the input stream's last period: after a reset the next `/wheel_states` is
    /// the new encoder reference, even if it repeats a stamp.
    fn restart(&mut self) {
        self.last = None;
        self.last_error = None;
    }
}

pioneer_node::log_variant!(Output);

impl NodeCore for OdomNode {
    type Input = Input;
    type Output = Output;
    type Error = OdomError;

    fn on(&mut self, input: Input, _now: Time) -> Result<Vec<Output>, OdomError> {
        Ok(match input {
            Input::WheelStates(m) => self.on_wheel_states(&m),
            Input::Reset => {
                self.core.reset();
                self.restart();
                let message = "odometry back at the odom origin; the next /wheel_states is the new encoder reference";
                vec![
                    Output::Log(Log::Info(format!("{}: {message}", self.services[0]))),
                    Output::Reset(TriggerResponse {
                        success: true,
                        message: message.into(),
                    }),
                ]
            }
            Input::SetPose(req) => {
                let frame = format!("{}{}", self.frame_prefix, self.params().odom_frame_id);
                let (line, success) = match pose_from_set_pose(&req, &frame) {
                    Ok(pose) => {
                        self.core.reset_to(pose);
                        self.restart();
                        (
                            Log::Info(format!(
                                "{}: estimate at ({:.3}, {:.3}) yaw {:.3}; the next /wheel_states is the new encoder reference",
                                self.services[1], pose.x_m, pose.y_m, pose.yaw_rad
                            )),
                            true,
                        )
                    }
                    Err(why) => (
                        Log::Warn(format!("{} refused: {why}", self.services[1])),
                        false,
                    ),
                };
                vec![
                    Output::Log(line),
                    Output::SetPose(SetMapResponse { success }),
                ]
            }
            Input::Params(p) => {
                self.core = OdometryNode::new(p)?;
                self.restart();
                vec![Output::Log(Log::Warn(
                    "parameters changed at run time: the estimate restarts at the odom origin"
                        .into(),
                ))]
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tests::joint_state as wheels;
    use msgs::{Header, Pose, PoseWithCovarianceStamped, Quaternion};

    fn odom_of(out: &[Output]) -> Vec<&Odometry> {
        out.iter()
            .filter_map(|o| match o {
                Output::Odom(o) => Some(&**o),
                _ => None,
            })
            .collect()
    }

    fn on(n: &mut OdomNode, i: Input) -> Vec<Output> {
        n.on(i, Time::from_nanos(0)).unwrap()
    }

    #[test]
    fn the_same_period_again_is_the_same_odom_not_a_second_step() {
        let mut n = OdomNode::new(Params::default(), "").unwrap();
        on(&mut n, Input::WheelStates(wheels(1.0, 0.0, 0.0)));
        let first = on(&mut n, Input::WheelStates(wheels(1.1, 2.0, 2.0)));
        let again = on(&mut n, Input::WheelStates(wheels(1.1, 2.0, 2.0)));
        assert_eq!(odom_of(&again), odom_of(&first)[..1]);
        let x = odom_of(&first)[0].pose.pose.position.x;
        assert!(x > 0.0, "{x}");
        assert_eq!(n.estimate().pose().x_m, x);
    }

    #[test]
    fn a_stream_of_the_same_refusal_is_one_warning() {
        let mut n = OdomNode::new(Params::default(), "").unwrap();
        let warnings = (0..5)
            .flat_map(|_| on(&mut n, Input::WheelStates(wheels(1.0, f64::NAN, 0.0))))
            .filter(|o| matches!(o, Output::Log(Log::Warn(w)) if w.starts_with("/wheel_states refused")))
            .count();
        assert_eq!(warnings, 1);
        assert_eq!(
            odom_of(&on(&mut n, Input::WheelStates(wheels(1.0, 0.0, 0.0)))).len(),
            1
        );
        let again = on(&mut n, Input::WheelStates(wheels(1.1, f64::NAN, 0.0)));
        assert!(
            matches!(&again[..], [Output::Log(Log::Warn(_))]),
            "{again:?}"
        );
    }

    #[test]
    fn set_pose_takes_the_prefixed_odom_frame_and_answers() {
        let mut n = OdomNode::new(Params::default(), "robot1/").unwrap();
        let req = |frame: &str| SetMapRequest {
            initial_pose: PoseWithCovarianceStamped {
                header: Header::new(Time::from_nanos(0), frame),
                pose: msgs::PoseWithCovariance {
                    pose: Pose {
                        position: msgs::Point {
                            x: 1.5,
                            y: -0.5,
                            z: 0.0,
                        },
                        orientation: Quaternion::from_yaw(0.0),
                    },
                    ..Default::default()
                },
            },
            ..Default::default()
        };
        let refused = on(&mut n, Input::SetPose(Box::new(req("odom"))));
        assert!(refused.contains(&Output::SetPose(SetMapResponse { success: false })));
        let done = on(&mut n, Input::SetPose(Box::new(req("robot1/odom"))));
        assert!(done.contains(&Output::SetPose(SetMapResponse { success: true })));
        assert_eq!(n.estimate().pose().x_m, 1.5);
        let reset = on(&mut n, Input::Reset);
        assert!(matches!(reset.last(), Some(Output::Reset(r)) if r.success));
        assert_eq!(n.estimate().pose().x_m, 0.0);
    }
}
