//! Node logging: one line per record on stderr, in rcutils' default format
//! (`[LEVEL] [secs.nanos] [node]: message`), and the same record on `/rosout`.

use std::sync::{Arc, OnceLock};

use crate::Pub;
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
    fn rosout_level(self) -> u8 {
        match self {
            Level::Debug => msgs::Log::DEBUG,
            Level::Info => msgs::Log::INFO,
            Level::Warn => msgs::Log::WARN,
            Level::Error => msgs::Log::ERROR,
            Level::Fatal => msgs::Log::FATAL,
        }
    }
}

struct Inner {
    name: String,
    min: Level,
    clock: Clock,
    /// The node's `/rosout` publisher (rcl's QoS), once the node has made it.
    rosout: OnceLock<Pub<msgs::Log>>,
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
    /// A logger printing records at `min` or above for node `name`, and publishing them on
    /// `rosout` when given.
    pub fn new(name: &str, min: Level, clock: Clock, rosout: Option<Pub<msgs::Log>>) -> Logger {
        let logger = Logger {
            inner: Arc::new(Inner {
                name: name.to_owned(),
                min,
                clock,
                rosout: OnceLock::new(),
            }),
        };
        if let Some(p) = rosout {
            logger.attach_rosout(p);
        }
        logger
    }

    /// From now on, records also go out on `rosout` (a second call is ignored).
    pub(crate) fn attach_rosout(&self, rosout: Pub<msgs::Log>) {
        let _ = self.inner.rosout.set(rosout);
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
        if let Some(p) = self.inner.rosout.get() {
            // A record that cannot go out is on stderr already; logging the failure would
            // only try /rosout again.
            let _ = p.publish(msgs::Log {
                stamp: t,
                level: level.rosout_level(),
                name: self.inner.name.clone(),
                msg: msg.to_owned(),
                file: String::new(),
                function: String::new(),
                line: 0,
            });
        }
    }

    /// Formats `msg` only if `level` is logged (a disabled debug line in a loop costs no
    /// allocation).
    fn emit(&self, level: Level, msg: impl std::fmt::Display) {
        if level >= self.inner.min {
            self.log(level, &msg.to_string());
        }
    }

    /// Logs at debug level.
    pub fn debug(&self, msg: impl std::fmt::Display) {
        self.emit(Level::Debug, msg);
    }
    /// Logs at info level.
    pub fn info(&self, msg: impl std::fmt::Display) {
        self.emit(Level::Info, msg);
    }
    /// Logs at warn level.
    pub fn warn(&self, msg: impl std::fmt::Display) {
        self.emit(Level::Warn, msg);
    }
    /// Logs at error level.
    pub fn error(&self, msg: impl std::fmt::Display) {
        self.emit(Level::Error, msg);
    }
}
