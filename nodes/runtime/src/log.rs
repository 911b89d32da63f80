//! Node logging: one line per record on stderr, in rcutils' default format
//! (`[LEVEL] [secs.nanos] [node]: message`), and the same record on `/rosout`.

use std::sync::Arc;

use ros2_client::{NodeLoggingHandle, RosoutRaw};

use crate::clock::Clock;

/// Severity, ordered as rcutils orders it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Debug.
    Debug,
    /// Info.
    Info,
    /// Warn.
    Warn,
    /// Error.
    Error,
    /// Fatal.
    Fatal,
}

impl Level {
    /// Parses `debug`, `info`, `warn`, `error`, `fatal`.
    pub fn parse(s: &str) -> Option<Level> {
        Some(match s {
            "debug" => Level::Debug,
            "info" => Level::Info,
            "warn" => Level::Warn,
            "error" => Level::Error,
            "fatal" => Level::Fatal,
            _ => return None,
        })
    }

    fn label(self) -> &'static str {
        match self {
            Level::Debug => "DEBUG",
            Level::Info => "INFO",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
            Level::Fatal => "FATAL",
        }
    }

    /// rcl_interfaces/msg/Log level byte.
    fn rosout_level(self) -> ros2_client::ros2::LogLevel {
        use ros2_client::ros2::LogLevel as L;
        match self {
            Level::Debug => L::Debug,
            Level::Info => L::Info,
            Level::Warn => L::Warn,
            Level::Error => L::Error,
            Level::Fatal => L::Fatal,
        }
    }
}

struct Inner {
    name: String,
    min: Level,
    clock: Clock,
    rosout: Option<NodeLoggingHandle>,
}

/// A cloneable logger for one node.
#[derive(Clone)]
pub struct Logger {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Logger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logger")
            .field("name", &self.inner.name)
            .finish()
    }
}

impl Logger {
    /// A logger printing records at `min` or above for node `name`.
    pub fn new(name: &str, min: Level, clock: Clock, rosout: Option<NodeLoggingHandle>) -> Logger {
        Logger {
            inner: Arc::new(Inner {
                name: name.to_owned(),
                min,
                clock,
                rosout,
            }),
        }
    }

    /// Logs one record.
    pub fn log(&self, level: Level, msg: &str) {
        if level < self.inner.min {
            return;
        }
        let t = self.inner.clock.now();
        eprintln!(
            "[{}] [{}.{:09}] [{}]: {msg}",
            level.label(),
            t.sec,
            t.nanosec,
            self.inner.name
        );
        if let Some(h) = &self.inner.rosout {
            h.rosout_raw(
                ros2_client::builtin_interfaces::Time::new(t.sec, t.nanosec),
                level.rosout_level(),
                &self.inner.name,
                msg,
                "",
                "",
                0,
            );
        }
    }

    /// Logs at debug level.
    pub fn debug(&self, msg: impl AsRef<str>) {
        self.log(Level::Debug, msg.as_ref());
    }
    /// Logs at info level.
    pub fn info(&self, msg: impl AsRef<str>) {
        self.log(Level::Info, msg.as_ref());
    }
    /// Logs at warn level.
    pub fn warn(&self, msg: impl AsRef<str>) {
        self.log(Level::Warn, msg.as_ref());
    }
    /// Logs at error level.
    pub fn error(&self, msg: impl AsRef<str>) {
        self.log(Level::Error, msg.as_ref());
    }
}
