//! Node time: the wall clock, or simulation time from `/clock` (rosgraph_msgs/msg/Clock)
//! when `use_sim_time` is true, as rclcpp's TimeSource does.
//!
//! ros2-client's own sim-time reader subscribes `/clock` as builtin_interfaces/msg/Time,
//! which Fast DDS publishers of rosgraph_msgs/msg/Clock never match (DESIGN.md, "Known
//! hazards"), so the runtime feeds this clock from its own, correctly typed subscription.
//!
//! That subscription is read lazily: [`Clock::now`] takes whatever `/clock` samples have
//! arrived, and only a caller waiting for sim time ([`Clock::wait_until`]) waits on the
//! reader. No thread wakes per `/clock` message. At 100 Hz of sim time and a simulation
//! running 50x faster than real time that is 5 000 wake-ups a second per node saved, which
//! on a 2-core machine was a third of the whole lockstep loop's CPU (README, "Results").

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration as StdDuration, Instant, SystemTime, UNIX_EPOCH};

use event_listener::{Event, EventListener};
use futures::FutureExt;
use msgs::Time;

/// The `/clock` reader a sim clock takes its time from.
pub type ClockSource = Arc<ros2_client::Subscription<msgs::Clock>>;

struct Inner {
    /// `None` for the wall clock; `Some(latest /clock, or None before the first one)`.
    sim: Option<Mutex<Option<Time>>>,
    /// The `/clock` subscription, once attached; without one only
    /// [`Clock::set_sim_time`] feeds the clock.
    source: OnceLock<ClockSource>,
    /// Set while one waiter waits on `source` (the others wait on `changed`).
    pumping: AtomicBool,
    changed: Event,
}

impl std::fmt::Debug for Inner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Clock")
            .field("sim", &self.sim)
            .field("has_source", &self.source.get().is_some())
            .finish()
    }
}

/// A cloneable handle on the node's clock.
#[derive(Clone, Debug)]
pub struct Clock {
    inner: Arc<Inner>,
}

/// The one waiter reading the `/clock` subscription; on drop (done or cancelled) the other
/// waiters are woken so one of them takes over.
struct Pump<'a>(&'a Inner);

impl<'a> Pump<'a> {
    fn try_acquire(inner: &'a Inner) -> Option<Pump<'a>> {
        inner
            .pumping
            .compare_exchange(false, true, Ordering::AcqRel, Ordering::Acquire)
            .ok()
            .map(|_| Pump(inner))
    }
}

impl Drop for Pump<'_> {
    fn drop(&mut self) {
        self.0.pumping.store(false, Ordering::Release);
        self.0.changed.notify(usize::MAX);
    }
}

/// Wall-clock time now, as a ROS Time since the Unix epoch.
pub fn wall_now() -> Time {
    let d = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    Time::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

impl Clock {
    /// The system clock.
    pub fn wall() -> Clock {
        Clock::with(None)
    }

    /// A simulation clock that reads 0 until its first `/clock` ([`Clock::attach`]) or
    /// [`Clock::set_sim_time`].
    pub fn sim() -> Clock {
        Clock::with(Some(Mutex::new(None)))
    }

    fn with(sim: Option<Mutex<Option<Time>>>) -> Clock {
        Clock {
            inner: Arc::new(Inner {
                sim,
                source: OnceLock::new(),
                pumping: AtomicBool::new(false),
                changed: Event::new(),
            }),
        }
    }

    /// Makes a sim clock follow the `/clock` samples of `source` (the first call wins;
    /// a wall clock ignores it).
    pub fn attach(&self, source: ClockSource) {
        if self.inner.sim.is_some() {
            let _ = self.inner.source.set(source);
        }
    }

    /// Takes the `/clock` samples that have arrived; the newest is in force.
    fn refresh(&self) {
        let Some(source) = self.inner.source.get() else {
            return;
        };
        let mut latest = None;
        // An undecodable sample is consumed by the take and skipped.
        while let Ok(Some((c, _))) = source.take() {
            latest = Some(c.clock);
        }
        if let Some(t) = latest {
            self.set_sim_time(t);
        }
    }

    /// Waits for the clock to change: on the `/clock` reader if no one else is, else for
    /// that one to pass a change on. `listener` was made before the caller last looked at
    /// the time, so no change in between is missed.
    async fn next_change(&self, listener: EventListener) {
        let source = self.inner.source.get();
        match source.and_then(|s| Pump::try_acquire(&self.inner).map(|p| (s, p))) {
            Some((source, _pump)) => {
                futures::select! {
                    m = source.async_take().fuse() => {
                        if let Ok((c, _)) = m {
                            self.set_sim_time(c.clock);
                        }
                    }
                    () = listener.fuse() => {}
                }
            }
            None => listener.await,
        }
    }

    /// Whether this clock follows `/clock`.
    pub fn is_sim(&self) -> bool {
        self.inner.sim.is_some()
    }

    /// Feeds a `/clock` value. Time never runs backwards here except by a jump back of the
    /// publisher (a sim reset), which is passed on, as rclcpp does.
    pub fn set_sim_time(&self, t: Time) {
        if let Some(sim) = &self.inner.sim {
            if let Ok(mut g) = sim.lock() {
                *g = Some(t);
            }
            self.inner.changed.notify(usize::MAX);
        }
    }

    /// Whether a sim clock has received its first `/clock` (a wall clock always has time).
    pub fn has_time(&self) -> bool {
        match &self.inner.sim {
            None => true,
            Some(sim) => {
                self.refresh();
                sim.lock().map(|g| g.is_some()).unwrap_or(false)
            }
        }
    }

    /// The current time: wall time, or the last `/clock` (zero before the first).
    pub fn now(&self) -> Time {
        match &self.inner.sim {
            None => wall_now(),
            Some(sim) => {
                self.refresh();
                sim.lock().ok().and_then(|g| *g).unwrap_or_default()
            }
        }
    }

    /// Waits until the clock reads at least `deadline`. On a sim clock this waits for
    /// `/clock` messages, so a paused simulation pauses the caller.
    pub async fn wait_until(&self, deadline: Time) {
        if self.inner.sim.is_none() {
            let now = wall_now().to_nanos();
            let left = deadline.to_nanos().saturating_sub(now);
            if left > 0 {
                smol::Timer::after(StdDuration::from_nanos(left as u64)).await;
            }
            return;
        }
        loop {
            let listener = self.inner.changed.listen();
            if self.has_time() && self.now() >= deadline {
                return;
            }
            self.next_change(listener).await;
        }
    }

    /// Waits `secs` seconds of this clock's time.
    pub async fn sleep(&self, secs: f64) {
        let deadline = Time::from_nanos(self.now().to_nanos() + (secs.max(0.0) * 1e9) as i64);
        self.wait_until(deadline).await;
    }

    /// Blocks the thread until a sim clock has its first `/clock`, or `timeout` passes.
    /// Returns whether it has time.
    pub fn wait_for_first_blocking(&self, timeout: StdDuration) -> bool {
        let end = Instant::now() + timeout;
        smol::block_on(async {
            loop {
                let listener = self.inner.changed.listen();
                if self.has_time() {
                    return true;
                }
                if Instant::now() >= end {
                    return false;
                }
                futures::select! {
                    () = self.next_change(listener).fuse() => {}
                    _ = smol::Timer::at(end).fuse() => {}
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_reads_zero_until_fed_and_then_follows() {
        let c = Clock::sim();
        assert!(!c.has_time());
        assert_eq!(c.now(), Time::default());
        c.set_sim_time(Time { sec: 5, nanosec: 0 });
        assert_eq!(c.now(), Time { sec: 5, nanosec: 0 });
    }

    #[test]
    fn sim_wait_until_returns_when_clock_passes_deadline() {
        let c = Clock::sim();
        let c2 = c.clone();
        let feeder = std::thread::spawn(move || {
            for ms in (0..=300).step_by(10) {
                std::thread::sleep(StdDuration::from_millis(1));
                c2.set_sim_time(Time::from_nanos(ms * 1_000_000));
            }
        });
        smol::block_on(c.wait_until(Time::from_nanos(200_000_000)));
        assert!(c.now().to_nanos() >= 200_000_000);
        feeder.join().unwrap();
    }

    #[test]
    fn wall_clock_is_near_system_time() {
        let c = Clock::wall();
        assert!(!c.is_sim() && c.has_time());
        assert!((c.now().to_secs_f64() - wall_now().to_secs_f64()).abs() < 1.0);
    }
}
