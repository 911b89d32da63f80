//! std_srvs: Trigger (request and response).

use serde::{Deserialize, Serialize};

use crate::schema::{RosMsg, TypeInfo};

/// std_srvs/srv/Trigger request. The `.srv` request is empty; the type support gives empty
/// structures one `uint8` member so that they have a size, and this struct mirrors that.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TriggerRequest {
    /// Always 0; present only so the structure is not empty.
    pub structure_needs_at_least_one_member: u8,
}

/// std_srvs/srv/Trigger response.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct TriggerResponse {
    /// Whether the trigger worked.
    pub success: bool,
    /// Informational, e.g. for error messages.
    pub message: String,
}

impl RosMsg for TriggerRequest {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "std_srvs",
        kind: "srv",
        name: "Trigger_Request",
        definition: "uint8 structure_needs_at_least_one_member\n",
        deps: &[],
        frame_fields: &[],
    };
}

impl RosMsg for TriggerResponse {
    const INFO: &'static TypeInfo = &TypeInfo {
        package: "std_srvs",
        kind: "srv",
        name: "Trigger_Response",
        definition: "bool success\nstring message\n",
        deps: &[],
        frame_fields: &[],
    };
}
