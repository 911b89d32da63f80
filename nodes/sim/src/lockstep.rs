//! Lockstep bookkeeping between the sim and the velocity controller, without DDS: which
//! `/motor_cmd` answer is due before the sim may step on.
//!
//! The controller answers each `/odom` (one per `/wheel_states`) with one `/motor_cmd`, in
//! order. With a delay of d periods, control period k + 1 runs on the answer to the
//! `/wheel_states` of period k − d, so the run does not depend on DDS timing. An answer given
//! up on (a wall-clock timeout) that arrives late is dropped, not applied a period late.

use std::collections::VecDeque;

/// What the sim does next after a `/wheel_states`.
#[derive(Debug, PartialEq)]
pub enum Due<T> {
    /// Apply this answer, then ask again.
    Apply(T),
    /// The due answer has not arrived: wait for the next `/motor_cmd` (or give up).
    Wait,
    /// Every due answer is applied: step on.
    Ready,
}

/// Counts published `/wheel_states` and applied answers; queues early answers.
#[derive(Debug)]
pub struct LockstepQueue<T> {
    delay: u64,
    published: u64,
    consumed: u64,
    queue: VecDeque<T>,
}

impl<T> LockstepQueue<T> {
    /// Lockstep with `delay_periods` of actuation delay (0 = strict).
    pub fn new(delay_periods: u32) -> Self {
        LockstepQueue {
            delay: u64::from(delay_periods),
            published: 0,
            consumed: 0,
            queue: VecDeque::new(),
        }
    }

    /// A `/motor_cmd` arrived.
    pub fn receive(&mut self, answer: T) {
        self.queue.push_back(answer);
    }

    /// A `/wheel_states` is about to go out (call before publishing it). Answers queued
    /// beyond those owed for earlier periods are late answers to periods given up on: they
    /// are dropped.
    pub fn publishing(&mut self) {
        let owed = self.published - self.consumed;
        while self.queue.len() as u64 > owed {
            self.queue.pop_front();
        }
        self.published += 1;
    }

    fn needed(&self) -> u64 {
        self.published.saturating_sub(self.delay)
    }

    /// The next step of the sim.
    pub fn next_due(&mut self) -> Due<T> {
        if self.consumed >= self.needed() {
            return Due::Ready;
        }
        match self.queue.pop_front() {
            Some(a) => {
                self.consumed += 1;
                Due::Apply(a)
            }
            None => Due::Wait,
        }
    }

    /// The due answers did not come in time: step on without them.
    pub fn give_up(&mut self) {
        self.consumed = self.needed();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_lockstep_applies_the_answer_to_the_period_just_published() {
        let mut q = LockstepQueue::new(0);
        q.publishing();
        assert_eq!(q.next_due(), Due::Wait);
        q.receive("answer 0");
        assert_eq!(q.next_due(), Due::Apply("answer 0"));
        assert_eq!(q.next_due(), Due::Ready);
    }

    #[test]
    fn one_period_delay_runs_on_the_answer_before_last() {
        let mut q = LockstepQueue::new(1);
        q.publishing(); // period 0: nothing owed yet
        assert_eq!(q.next_due(), Due::Ready);
        q.receive(0);
        q.publishing(); // period 1 runs on the answer to period 0
        q.receive(1); // already here, but not due until period 2
        assert_eq!(q.next_due(), Due::Apply(0));
        assert_eq!(q.next_due(), Due::Ready);
        q.publishing();
        assert_eq!(q.next_due(), Due::Apply(1));
        assert_eq!(q.next_due(), Due::Ready);
    }

    #[test]
    fn a_late_answer_to_a_period_given_up_on_is_dropped() {
        let mut q = LockstepQueue::new(0);
        q.publishing();
        assert_eq!(q.next_due(), Due::Wait);
        q.give_up();
        assert_eq!(q.next_due(), Due::Ready);
        q.receive("late answer 0");
        q.publishing();
        // Period 1 must not run on the late answer to period 0.
        assert_eq!(q.next_due(), Due::Wait);
        q.receive("answer 1");
        assert_eq!(q.next_due(), Due::Apply("answer 1"));
    }
}
