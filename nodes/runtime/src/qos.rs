//! The QoS presets of DESIGN.md's topic table, matching rclcpp's named profiles.

use std::time::Duration;

use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

const BLOCK_WHEN_FULL: Duration = Duration::from_millis(100);

fn base(reliable: bool, depth: usize) -> QosProfile {
    let mut q = QosProfile::publisher_default().history(History::KeepLast { depth });
    if !reliable {
        q = q.reliability(Reliability::BestEffort);
    } else {
        q = q.reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(BLOCK_WHEN_FULL),
        });
    }
    q.durability(Durability::Volatile)
}

/// rclcpp's `SensorDataQoS`: best effort, volatile, keep last 5 (sonar ranges, echoes).
pub fn sensor_data() -> QosProfile {
    base(false, 5)
}

/// Reliable, volatile, keep last `depth` (the default profile with depth 10 for most topics).
pub fn reliable(depth: usize) -> QosProfile {
    base(true, depth)
}

/// Reliable, transient local, keep last `depth`: latched topics (`/executor/status`,
/// `/arm/target`); late joiners get the last value.
pub fn transient_local(depth: usize) -> QosProfile {
    base(true, depth).durability(Durability::TransientLocal)
}

/// tf2's `DynamicBroadcasterQoS`/listener QoS for `/tf`: reliable, volatile, keep last 100.
pub fn tf() -> QosProfile {
    base(true, 100)
}

/// tf2's `StaticBroadcasterQoS` for `/tf_static`: reliable, transient local, keep last 1
/// (tf2 uses depth 1 and puts every static transform in one message).
pub fn tf_static() -> QosProfile {
    transient_local(1)
}

/// rclcpp's `ClockQoS` for `/clock`: best effort, volatile, keep last 1.
pub fn clock() -> QosProfile {
    base(false, 1)
}

/// rcl's `/rosout` QoS (Jazzy `rcl_qos_profile_rosout_default`): reliable, transient local,
/// keep last 1000, lifespan 10 s.
pub fn rosout() -> QosProfile {
    transient_local(1000).lifespan(Some(ROSOUT_LIFESPAN))
}

/// How long a `/rosout` record is offered to late joiners [s] (rcl: 10 s).
pub const ROSOUT_LIFESPAN: Duration = Duration::from_secs(10);

/// Parameter and other services: reliable, volatile, keep last 10 (`rmw_qos_profile_services_default`).
pub fn services() -> QosProfile {
    base(true, 10)
}
