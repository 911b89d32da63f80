//! Node time: the wall clock, or simulation time from `/clock` (rosgraph_msgs/msg/Clock)
//! when `use_sim_time` is true, as rclcpp's TimeSource does.
//!
//! ros2-client's own sim-time reader subscribes `/clock` as builtin_interfaces/msg/Time,
//! which Fast DDS publishers of rosgraph_msgs/msg/Clock never match (DESIGN.md, "Known
//! hazards"), so the runtime feeds this clock from its own, correctly typed subscription.

use std::sync::{Arc, Mutex};
use std::time::{Duration as StdDuration, SystemTime, UNIX_EPOCH};

use event_listener::{Event, Listener};
use msgs::Time;

#[derive(Debug)]
struct Inner {
    /// `None` for the wall clock; `Some(latest /clock, or None before the first one)`.
    sim: Option<Mutex<Option<Time>>>,
    changed: Event,
}

/// A cloneable handle on the node's clock.
#[derive(Clone, Debug)]
pub struct Clock {
    inner: Arc<Inner>,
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
        Clock {
            inner: Arc::new(Inner {
                sim: None,
                changed: Event::new(),
            }),
        }
    }

    /// A simulation clock that reads 0 until [`Clock::set_sim_time`] is first called.
    pub fn sim() -> Clock {
        Clock {
            inner: Arc::new(Inner {
                sim: Some(Mutex::new(None)),
                changed: Event::new(),
            }),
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
            Some(sim) => sim.lock().map(|g| g.is_some()).unwrap_or(false),
        }
    }

    /// The current time: wall time, or the last `/clock` (zero before the first).
    pub fn now(&self) -> Time {
        match &self.inner.sim {
            None => wall_now(),
            Some(sim) => sim.lock().ok().and_then(|g| *g).unwrap_or_default(),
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
            listener.await;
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
        let end = std::time::Instant::now() + timeout;
        loop {
            let listener = self.inner.changed.listen();
            if self.has_time() {
                return true;
            }
            let now = std::time::Instant::now();
            if now >= end {
                return false;
            }
            listener.wait_timeout(end - now);
        }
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
