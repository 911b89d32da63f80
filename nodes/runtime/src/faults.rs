//! Faults of the graph that a node lives through, each handled once, here: a publication
//! whose reliable send window is full (a reader that vanished without leaving, e.g. after
//! `kill -9`, never acknowledges again) and a sample that does not decode (wrong CDR under
//! our type name, cut short, a sequence length of 2^31). Each is counted and logged once
//! per streak ([`pioneer_node::Streak`]), and the node goes on: one dead or hostile peer
//! must not end the nodes that talk to it.

use pioneer_node::Streak;
use ros2_client::ReadError;

use crate::log::Logger;

/// A [`Streak`] whose lines go to a node's log (none: the logger's own `/rosout`).
#[derive(Debug)]
pub(crate) struct LoggedStreak {
    pub(crate) streak: Streak,
    pub(crate) log: Option<Logger>,
}

impl LoggedStreak {
    /// Counts one fault, logging the first of a streak (see [`Streak::fault`]).
    pub(crate) fn fault(&self, detail: impl FnOnce() -> String) {
        if let (Some(line), Some(log)) = (self.streak.fault(detail), &self.log) {
            log.warn(line);
        }
    }

    /// A success, logging the end of a reported streak.
    pub(crate) fn ok(&self) {
        if let (Some(line), Some(log)) = (self.streak.ok(), &self.log) {
            log.info(line);
        }
    }

    /// A read that failed: one that did not decode (wrong CDR, cut short, an absurd
    /// length: a `what`, "sample" or "request", of a broken or hostile peer) is counted
    /// (`Ok`); an error of the DDS stack itself is given back.
    pub(crate) fn undecodable(&self, what: &str, e: ReadError) -> Result<(), ReadError> {
        match e {
            ReadError::Deserialization { .. } | ReadError::Malformed => {
                self.fault(|| format!("a {what} that does not decode ({e})"));
                Ok(())
            }
            e => Err(e),
        }
    }
}
