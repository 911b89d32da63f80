//! Transient-local publishers that give a late joiner what an rclcpp publisher gives it: the
//! newest sample, not a backlog.
//!
//! Why the runtime needs this: a rustdds 0.15 writer keeps its samples in a send buffer that
//! is trimmed to the History depth only by a cache-cleaning timer (every 6 s), and only below
//! the point every matched reliable reader has acknowledged; with no reader matched nothing is
//! trimmed at all (`Writer::remove_all_acked_changes_but_keep_depth`, and
//! `WriterSendBuffer::insert_locked` trims on insert for volatile writers only). A newly
//! matched reader is sent a HEARTBEAT covering the whole buffer and repaired with every sample
//! in it, so a keep-last-1 latched topic gave a late joiner every value ever published (or
//! everything since the last cleaning). Neither the crate nor its QoS (ResourceLimits,
//! Lifespan) can shorten that buffer from outside.
//!
//! What we do instead: every publication after the first goes out on a fresh DDS writer, whose
//! buffer holds that sample alone, and the writer it supersedes is dropped (leaving the graph)
//! [`LINGER`] after its own sample was written, so readers already matched to it take that
//! sample first (a rustdds reader cannot take samples of a writer that has left). A late
//! joiner therefore gets exactly the newest sample, except in the [`LINGER`] window after two
//! publications that came closer together than [`LINGER`], when it gets those two.
//!
//! Only the first writer of a topic is made through the ros2-client node (so it is in the
//! node's `ros_discovery_info`, and rclpy's graph names the node); every fresh one after it
//! is made on the participant directly. ros2-client 0.12 never forgets a writer it made
//! (`Node::add_writer` keeps its GID for good) and republishes the node's whole entity list
//! on `ros_discovery_info` for each new one, and that writer (transient local) keeps every
//! such sample while no reader of the topic is matched (none of our nodes reads it): the
//! executor, whose status and `/rosout` rotate a writer per publication, held 10.5 MB of
//! those lists after 6 minutes of the soak, growing as the square of the writers made
//! (README, Soak). The price: `ros2 topic info -v` shows a latched topic's later writers
//! without their node's name.
//!
//! With a lifespan (rcl's `/rosout`: keep last 1000, 10 s) a writer takes samples for half
//! the lifespan before a fresh one takes over, and one whose first sample has reached the
//! lifespan is replaced by an empty one, so a late joiner never gets an expired record (the
//! rustdds writer advertises a Lifespan but does not apply it to its own history).

use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

use msgs::RosMsg;
use ros2_client::WriteError;
use ros2_client::{Publisher, QosProfile};
use rustdds::no_key::DataWriterCdr;
use rustdds::{QosPolicies, Topic};

/// How long a superseded writer stays after its sample was written [s]: time for matched
/// readers to receive and take it.
pub const LINGER: Duration = Duration::from_millis(500);

/// What the retirer thread does at a given time.
enum Job {
    /// Drops a superseded writer (it leaves the graph).
    Drop(Box<dyn Send>),
    /// Runs a check (not run if the node stops first).
    Run(Box<dyn FnOnce() + Send>),
    /// The node stops: drop everything pending, run nothing, end the thread.
    Stop,
}

/// Drops superseded writers and expires old samples when their time is up, on a thread of
/// its own (one per node).
#[derive(Clone)]
pub(crate) struct Retirer {
    tx: Sender<(Instant, Job)>,
}

impl Retirer {
    /// Starts the thread; join the handle after [`Retirer::stop`].
    pub(crate) fn start() -> Result<(Retirer, std::thread::JoinHandle<()>), crate::WireError> {
        let (tx, rx) = channel::<(Instant, Job)>();
        let handle = std::thread::Builder::new()
            .name("latched-retirer".into())
            .spawn(move || retire_loop(&rx))
            .map_err(|e| crate::WireError::Thread {
                what: "latched writer",
                reason: e.to_string(),
            })?;
        Ok((Retirer { tx }, handle))
    }

    /// Drops every pending writer and check now (the node is stopping) and ends the thread.
    pub(crate) fn stop(&self) {
        self.at(Instant::now(), Job::Stop);
    }

    fn at(&self, at: Instant, job: Job) {
        // The thread ends only when every sender is gone, so a send cannot fail while we
        // hold one; if it did, dropping the job here is the right outcome anyway.
        let _ = self.tx.send((at, job));
    }
}

fn retire_loop(rx: &Receiver<(Instant, Job)>) {
    let mut pending: Vec<(Instant, Job)> = Vec::new();
    loop {
        let now = Instant::now();
        let (ready, later): (Vec<_>, Vec<_>) = pending.drain(..).partition(|(at, _)| *at <= now);
        pending = later;
        for (_, job) in ready {
            match job {
                Job::Drop(item) => drop(item),
                Job::Run(f) => f(),
                Job::Stop => return,
            }
        }
        let next = pending.iter().map(|(at, _)| *at).min();
        let got = match next {
            Some(at) => rx.recv_timeout(at.saturating_duration_since(Instant::now())),
            None => rx.recv().map_err(|_| RecvTimeoutError::Disconnected),
        };
        match got {
            Ok(item) => pending.push(item),
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
    }
}

/// One DDS writer of a latched topic.
enum Writer<M: RosMsg> {
    /// The first, made through the node: it is in the node's `ros_discovery_info`.
    Node(Publisher<M>),
    /// A fresh one, made on the participant (the module's doc says why).
    Raw(DataWriterCdr<M>),
}

impl<M: RosMsg> Writer<M> {
    fn publish(&self, msg: M) -> Result<(), WriteError<()>> {
        match self {
            Writer::Node(p) => p.publish(msg).map_err(WriteError::forget_data),
            // What ros2-client's `Publisher::publish` does: the source timestamp is now.
            Writer::Raw(w) => w
                .write(msg, Some(rustdds::Timestamp::now()))
                .map_err(|e| WriteError::from(e).forget_data()),
        }
    }
}

struct Current<M: RosMsg> {
    writer: Writer<M>,
    /// Counts writers, so a scheduled expiry knows whether its writer is still current.
    generation: u64,
    /// When `writer` wrote its first and its last sample; `None` while it has written none.
    first_written: Option<Instant>,
    last_written: Option<Instant>,
}

/// How long a writer's samples are kept for late joiners.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Retention {
    /// A publication on a writer whose first sample is this old or older goes out on a fresh
    /// writer (zero: every publication after the first).
    pub rotate_after: Duration,
    /// A writer whose first sample is this old is replaced by an empty one.
    pub lifespan: Option<Duration>,
}

impl Retention {
    /// Keep last 1: the newest sample only.
    pub(crate) const NEWEST: Retention = Retention {
        rotate_after: Duration::ZERO,
        lifespan: None,
    };

    /// Samples younger than `lifespan` (rcl's `/rosout`): a writer takes samples for half
    /// the lifespan and is emptied when its first sample expires, so a late joiner gets
    /// records of the last `lifespan / 2` to `lifespan`, never older.
    pub(crate) fn lifespan(lifespan: Duration) -> Retention {
        Retention {
            rotate_after: lifespan / 2,
            lifespan: Some(lifespan),
        }
    }
}

/// A transient-local publisher whose late joiners get only what `Retention` keeps.
// Field order is drop order: the writers go before `maker`'s context (see `Maker`).
pub(crate) struct Latched<M: RosMsg> {
    current: Arc<Mutex<Current<M>>>,
    retirer: Retirer,
    retention: Retention,
    maker: Maker,
}

/// Why a latched publisher's DDS publisher or one of its writers could not be made. DDS's
/// reasons print as their `Debug` text, as they always have.
#[derive(Debug, thiserror::Error)]
pub(crate) enum MakeWriterError {
    /// The runtime dropped the node: no writer is made after that.
    #[error("the node has stopped")]
    NodeStopped,
    /// A thread panicked holding the node.
    #[error("node lock poisoned")]
    NodePoisoned,
    /// The node refused the first writer.
    #[error("{0:?}")]
    First(ros2_client::CreateError),
    /// The participant refused a fresh writer.
    #[error("{0:?}")]
    Fresh(rustdds::dds::CreateError),
    /// The participant refused the DDS publisher the fresh writers are made on.
    #[error("DDS publisher: {0:?}")]
    Publisher(rustdds::dds::CreateError),
}

/// What it takes to make another writer on the topic.
///
/// The node is held weakly: it leaves the graph when the runtime drops it, whoever still
/// holds a latched publisher (the logger's `/rosout` one may outlive the runtime); no new
/// writer is made after that. The context keeps the participant's event loop up until the
/// last latched writer has left (dropped after it, a writer's removal finds the loop gone
/// and rustdds logs `Cannot remove Writer … Disconnected`).
#[derive(Clone)]
struct Maker {
    node: Weak<Mutex<ros2_client::Node>>,
    topic: Topic,
    qos: QosProfile,
    /// The DDS publisher the fresh writers are made on (ros2-client's default QoS).
    dds: rustdds::Publisher,
    context: ros2_client::Context,
}

impl Maker {
    /// The first writer, made through the node.
    fn first<M: RosMsg>(&self) -> Result<Writer<M>, MakeWriterError> {
        let node = self.node.upgrade().ok_or(MakeWriterError::NodeStopped)?;
        let mut node = node.lock().map_err(|_| MakeWriterError::NodePoisoned)?;
        node.create_publisher::<M>(&self.topic, Some(self.qos.clone()))
            .map(Writer::Node)
            .map_err(MakeWriterError::First)
    }

    /// A fresh writer, made on the participant while the node runs.
    fn fresh<M: RosMsg>(&self) -> Result<Writer<M>, MakeWriterError> {
        if self.node.strong_count() == 0 {
            return Err(MakeWriterError::NodeStopped);
        }
        self.dds
            .create_datawriter_no_key::<M, _>(
                &self.topic,
                Some(QosPolicies::from(self.qos.clone())),
            )
            .map(Writer::Raw)
            .map_err(MakeWriterError::Fresh)
    }
}

impl<M: RosMsg> Latched<M> {
    /// A latched publisher on `topic` with `qos`; its first writer is made at once so the
    /// endpoint is in the graph before the first publication.
    pub(crate) fn new(
        node: Arc<Mutex<ros2_client::Node>>,
        context: ros2_client::Context,
        topic: Topic,
        qos: QosProfile,
        retention: Retention,
        retirer: Retirer,
    ) -> Result<Latched<M>, MakeWriterError> {
        let dds = context
            .domain_participant()
            .create_publisher(&QosPolicies::from(QosProfile::publisher_default()))
            .map_err(MakeWriterError::Publisher)?;
        let maker = Maker {
            node: Arc::downgrade(&node),
            topic,
            qos,
            dds,
            context,
        };
        let writer = maker.first()?;
        Ok(Latched {
            maker,
            retention,
            current: Arc::new(Mutex::new(Current {
                writer,
                generation: 0,
                first_written: None,
                last_written: None,
            })),
            retirer,
        })
    }

    /// Publishes `msg`, on a fresh writer when the current one's first sample is old enough.
    /// A full send window is `WouldBlock`, as for any writer (the caller counts it).
    pub(crate) fn publish(&self, msg: M) -> Result<(), WriteError<()>> {
        let mut current = self.current.lock().map_err(|_| WriteError::Poisoned {
            reason: "latched publisher lock poisoned".to_owned(),
            data: (),
        })?;
        let now = Instant::now();
        if current
            .first_written
            .is_some_and(|first| now.duration_since(first) >= self.retention.rotate_after)
        {
            let fresh = self.maker.fresh().map_err(|e| WriteError::Internal {
                reason: e.to_string(),
            })?;
            self.replace(&mut current, fresh, now);
        }
        current.writer.publish(msg)?;
        if current.first_written.is_none() {
            current.first_written = Some(now);
            if let Some(lifespan) = self.retention.lifespan {
                self.expire_at(now + lifespan, current.generation);
            }
        }
        current.last_written = Some(now);
        Ok(())
    }

    /// Makes `fresh` the current writer; the old one leaves [`LINGER`] after its last sample.
    fn replace(&self, current: &mut Current<M>, fresh: Writer<M>, now: Instant) {
        let old = std::mem::replace(&mut current.writer, fresh);
        let leave = current
            .last_written
            .map_or(now, |last| (last + LINGER).max(now));
        current.generation += 1;
        current.first_written = None;
        current.last_written = None;
        // The tuple drops the writer first, then the context that keeps the participant up.
        self.retirer.at(
            leave,
            Job::Drop(Box::new((old, self.maker.context.clone()))),
        );
    }

    /// At `at`, empties the writer of `generation` if it is still the current one.
    fn expire_at(&self, at: Instant, generation: u64) {
        let me = Latched {
            maker: self.maker.clone(),
            retention: self.retention,
            current: Arc::clone(&self.current),
            retirer: self.retirer.clone(),
        };
        self.retirer.at(
            at,
            Job::Run(Box::new(move || {
                let Ok(mut current) = me.current.lock() else {
                    return;
                };
                if current.generation != generation {
                    return;
                }
                if let Ok(fresh) = me.maker.fresh() {
                    // Expired: nothing of the old writer's may reach a late joiner.
                    current.last_written = None;
                    me.replace(&mut current, fresh, Instant::now());
                }
            })),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// Sets its flag when dropped.
    struct Flag(Arc<AtomicBool>);
    impl Drop for Flag {
        fn drop(&mut self) {
            self.0.store(true, Ordering::SeqCst);
        }
    }

    fn wait_for(flag: &AtomicBool, limit: Duration) -> bool {
        let end = Instant::now() + limit;
        while Instant::now() < end {
            if flag.load(Ordering::SeqCst) {
                return true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        flag.load(Ordering::SeqCst)
    }

    #[test]
    fn a_retired_item_is_dropped_when_due_and_not_before() {
        let (retirer, thread) = Retirer::start().unwrap();
        let dropped = Arc::new(AtomicBool::new(false));
        retirer.at(
            Instant::now() + Duration::from_millis(300),
            Job::Drop(Box::new(Flag(Arc::clone(&dropped)))),
        );
        std::thread::sleep(Duration::from_millis(50));
        assert!(!dropped.load(Ordering::SeqCst), "dropped before its time");
        assert!(wait_for(&dropped, Duration::from_secs(5)), "never dropped");
        retirer.stop();
        thread.join().unwrap();
    }

    #[test]
    fn a_check_runs_when_due() {
        let (retirer, thread) = Retirer::start().unwrap();
        let ran = Arc::new(AtomicBool::new(false));
        let r = Arc::clone(&ran);
        retirer.at(
            Instant::now() + Duration::from_millis(20),
            Job::Run(Box::new(move || r.store(true, Ordering::SeqCst))),
        );
        assert!(
            wait_for(&ran, Duration::from_secs(5)),
            "the check never ran"
        );
        retirer.stop();
        thread.join().unwrap();
    }

    #[test]
    fn stop_drops_what_is_pending_and_runs_no_check() {
        let (retirer, thread) = Retirer::start().unwrap();
        let dropped = Arc::new(AtomicBool::new(false));
        let ran = Arc::new(AtomicBool::new(false));
        let later = Instant::now() + Duration::from_secs(3600);
        retirer.at(later, Job::Drop(Box::new(Flag(Arc::clone(&dropped)))));
        let r = Arc::clone(&ran);
        retirer.at(
            later,
            Job::Run(Box::new(move || r.store(true, Ordering::SeqCst))),
        );
        retirer.stop();
        thread.join().unwrap();
        assert!(dropped.load(Ordering::SeqCst), "stop left a writer behind");
        assert!(!ran.load(Ordering::SeqCst), "stop ran a pending check");
    }

    #[test]
    fn a_writer_refused_says_why_in_the_texts_the_nodes_always_printed() {
        assert_eq!(
            MakeWriterError::NodeStopped.to_string(),
            "the node has stopped"
        );
        assert_eq!(
            MakeWriterError::NodePoisoned.to_string(),
            "node lock poisoned"
        );
        let dds = || rustdds::dds::CreateError::Internal {
            reason: "x".to_owned(),
        };
        // DDS's reasons in their Debug text, as `format!("{e:?}")` gave them
        assert_eq!(
            MakeWriterError::Publisher(dds()).to_string(),
            r#"DDS publisher: Internal { reason: "x" }"#
        );
        assert_eq!(
            MakeWriterError::Fresh(dds()).to_string(),
            r#"Internal { reason: "x" }"#
        );
        let node = || ros2_client::CreateError::Poisoned {
            reason: "x".to_owned(),
        };
        assert_eq!(
            MakeWriterError::First(node()).to_string(),
            r#"Poisoned { reason: "x" }"#
        );
    }

    #[test]
    fn retention_newest_rotates_on_every_publication_and_lifespan_at_half() {
        assert_eq!(Retention::NEWEST.rotate_after, Duration::ZERO);
        assert_eq!(Retention::NEWEST.lifespan, None);
        let r = Retention::lifespan(Duration::from_secs(10));
        assert_eq!(r.rotate_after, Duration::from_secs(5));
        assert_eq!(r.lifespan, Some(Duration::from_secs(10)));
    }
}
