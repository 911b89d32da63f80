//! tf2_msgs: TFMessage.

use serde::{Deserialize, Serialize};

use crate::TransformStamped;
use crate::schema::ros_msg;

/// tf2_msgs/msg/TFMessage, the type of `/tf` and `/tf_static`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_msg!(
    TfMessage,
    "tf2_msgs",
    "TFMessage",
    "geometry_msgs/TransformStamped[] transforms\n",
    [TransformStamped],
    frames[transforms]
);
