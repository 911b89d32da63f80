//! rosgraph_msgs: Clock, the type of `/clock`.

use serde::{Deserialize, Serialize};

use crate::Time;
use crate::schema::ros_msg;

/// rosgraph_msgs/msg/Clock: the simulation time, published on `/clock`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clock {
    /// Current simulated time.
    pub clock: Time,
}
ros_msg!(
    Clock,
    "rosgraph_msgs",
    "Clock",
    "builtin_interfaces/Time clock\n",
    [Time]
);
