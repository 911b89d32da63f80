//! ROS ↔ DDS names (the `rt/` topic prefix and the `pkg::msg::dds_::Type_` type mangling).

/// `rt/cmd_vel` → `/cmd_vel`; `None` for non-topic DDS names (services, discovery).
pub fn ros_topic_from_dds(dds_name: &str) -> Option<String> {
    dds_name.strip_prefix("rt/").map(|rest| format!("/{rest}"))
}

/// `/cmd_vel` → `rt/cmd_vel`.
pub fn dds_topic_from_ros(ros_name: &str) -> String {
    format!("rt/{}", ros_name.trim_start_matches('/'))
}

/// `geometry_msgs::msg::dds_::Twist_` → `geometry_msgs/msg/Twist`.
pub fn ros_type_from_dds(dds_type: &str) -> Option<String> {
    let parts: Vec<&str> = dds_type.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => {
            let name = name.strip_suffix('_')?;
            Some(format!("{pkg}/{kind}/{name}"))
        }
        _ => None,
    }
}

/// `geometry_msgs/msg/Twist` → `geometry_msgs::msg::dds_::Twist_`.
pub fn dds_type_from_ros(ros_type: &str) -> Option<String> {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] if !pkg.is_empty() && !name.is_empty() => {
            Some(format!("{pkg}::{kind}::dds_::{name}_"))
        }
        _ => None,
    }
}

/// The `typehash=RIHS01_…;` entry rmw puts in an endpoint's USER_DATA, if present. As
/// rustdds hands it over, the text may still carry its CDR length prefix and padding.
pub fn type_hash_from_user_data(user_data: &[u8]) -> Option<String> {
    const KEY: &[u8] = b"typehash=";
    let start = user_data.windows(KEY.len()).position(|w| w == KEY)? + KEY.len();
    let value: Vec<u8> = user_data[start..]
        .iter()
        .copied()
        .take_while(|&b| b != b';' && b != 0)
        .collect();
    String::from_utf8(value)
        .ok()
        .filter(|v| v.starts_with("RIHS"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        assert_eq!(
            ros_topic_from_dds("rt/sonar/range_00").as_deref(),
            Some("/sonar/range_00")
        );
        assert_eq!(
            ros_topic_from_dds("rq/recorder/get_parametersRequest"),
            None
        );
        assert_eq!(dds_topic_from_ros("/odom"), "rt/odom");
        let t = "nav_msgs::msg::dds_::Odometry_";
        assert_eq!(
            ros_type_from_dds(t).as_deref(),
            Some("nav_msgs/msg/Odometry")
        );
        assert_eq!(
            dds_type_from_ros("nav_msgs/msg/Odometry").as_deref(),
            Some(t)
        );
        assert_eq!(ros_type_from_dds("SomeType"), None);
    }

    #[test]
    fn type_hash_is_read_from_user_data() {
        let ud = b"typehash=RIHS01_abc123;";
        assert_eq!(
            type_hash_from_user_data(ud).as_deref(),
            Some("RIHS01_abc123")
        );
        assert_eq!(type_hash_from_user_data(b""), None);
        assert_eq!(type_hash_from_user_data(&[0xff, 0xfe]), None);
    }
}
