//! The one error type of the crate: every failure names what was wrong and what was expected.

use thiserror::Error;

/// Errors of the arm model, the learning problem and the policy file.
#[derive(Debug, Error)]
pub enum ArmError {
    /// The params file cannot be read, is not YAML of the `arm: ros__parameters:` shape, or
    /// has an unknown key, a mistyped value or one out of range: as every node's
    /// `--params-file` is refused, naming the file and the key.
    #[error(transparent)]
    ParamsFile(#[from] pioneer_params::table::ParamError),
    /// Parameters set in code are out of range (the refusal names the key).
    #[error("arm parameters: {0}")]
    Params(pioneer_params::Refusal),
    /// A message from the wire does not have the expected shape.
    #[error("bad message on {topic}: {reason}")]
    Message {
        /// Topic (default name) the message came from.
        topic: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A joint velocity command the arm does not take.
    #[error(transparent)]
    Command(#[from] crate::ticker::CommandRefused),
    /// A training or environment setting is out of range.
    #[error("config `{key}`: expected {expected}, got {got}")]
    Config {
        /// Name of the setting.
        key: &'static str,
        /// What a valid value looks like.
        expected: String,
        /// The offending value.
        got: String,
    },
    /// The policy file is truncated, malformed or does not match the executor's setup.
    #[error("policy file {path}: {reason}")]
    PolicyFile {
        /// Path of the file.
        path: String,
        /// Why it was refused.
        reason: String,
    },
    /// A policy does not fit the run that would use it (the executor's or a fine-tuning
    /// trainer's arm and goal).
    #[error("{0}")]
    Mismatch(String),
    /// An episode ended before its first decision (a learner has nothing to learn from it).
    #[error("an episode ended ({0}) before its first decision: the arm was touching at its reset")]
    NoDecision(&'static str),
    /// Reading or writing a file failed.
    #[error("{path}: {error}")]
    Io {
        /// Path of the file.
        path: String,
        /// The OS error (part of the message, not `source()`, so it prints once).
        error: std::io::Error,
    },
}
