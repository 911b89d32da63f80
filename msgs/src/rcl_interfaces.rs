//! rcl_interfaces: Log, the type of `/rosout`.

use serde::{Deserialize, Serialize};

use crate::Time;
use crate::schema::ros_msg;

/// rcl_interfaces/msg/Log: one log record as rcl publishes it on `/rosout`.
#[derive(Serialize, Deserialize, Clone, Debug, Default, PartialEq, Eq)]
pub struct Log {
    /// When the record was made (node clock).
    pub stamp: Time,
    /// Severity: [`Log::DEBUG`] … [`Log::FATAL`].
    pub level: u8,
    /// Logger name (rcl: the node's logger, e.g. `sim`).
    pub name: String,
    /// The message text.
    pub msg: String,
    /// Source file of the record.
    pub file: String,
    /// Function of the record.
    pub function: String,
    /// Line of the record.
    pub line: u32,
}
ros_msg!(
    Log,
    "rcl_interfaces",
    "Log",
    "uint8 DEBUG=10\nuint8 INFO=20\nuint8 WARN=30\nuint8 ERROR=40\nuint8 FATAL=50\nbuiltin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\nstring function\nuint32 line\n",
    [Time]
);

impl Log {
    /// Debug level.
    pub const DEBUG: u8 = 10;
    /// Info level.
    pub const INFO: u8 = 20;
    /// Warn level.
    pub const WARN: u8 = 30;
    /// Error level.
    pub const ERROR: u8 = 40;
    /// Fatal level.
    pub const FATAL: u8 = 50;
}
