//! Where the hand's loops get their time: a [`Clock`] gives the time now and sleeps until a
//! deadline, waking for a stop flag (Ctrl-C). [`RealTime`] is the wall clock, the default of
//! every [`Hand`](crate::Hand) and what the CLI runs on; [`SimulatedClock`] is a clock that
//! only moves when someone sleeps on it, so that a test runs the session (and, in lockstep,
//! `proprio-virtual`'s virtual hand) in simulated time, as fast as the machine goes and with the
//! same result on a loaded machine as on an idle one.
//!
//! The session reads its clock from the hand it drives ([`Hand::clock`](crate::Hand::clock)):
//! the clock belongs to the hardware, and a simulated hand lives in simulated time.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A source of time for the hand's loops.
pub trait Clock: Send + Sync + std::fmt::Debug {
    /// The time now.
    fn now(&self) -> Instant;
    /// Sleeps until `deadline`, waking at least every 10 ms to check `stop`. Returns false if
    /// stopped (then the deadline may not have been reached).
    fn sleep_until(&self, deadline: Instant, stop: &AtomicBool) -> bool;
    /// Sleeps for `d`, not interruptible.
    fn sleep(&self, d: Duration) {
        self.sleep_until(self.now() + d, &AtomicBool::new(false));
    }
}

/// The wall clock: [`Instant::now`] and the thread's sleep.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RealTime;

impl Clock for RealTime {
    fn now(&self) -> Instant {
        Instant::now()
    }

    /// Wakes at least every 10 ms to check `stop`; spins the last 1.5 ms for a precise wake-up.
    fn sleep_until(&self, t: Instant, stop: &AtomicBool) -> bool {
        loop {
            if stop.load(Ordering::SeqCst) {
                return false;
            }
            let now = Instant::now();
            if now >= t {
                return true;
            }
            let left = t - now;
            if left > Duration::from_micros(1500) {
                std::thread::sleep(
                    (left - Duration::from_micros(1000)).min(Duration::from_millis(10)),
                );
            } else {
                std::thread::yield_now();
            }
        }
    }
}

/// Simulated time: it starts at 0 and moves only when a thread sleeps on it (the sleep returns
/// at once, with the clock at the deadline) or [`SimulatedClock::advance`] moves it. Work done
/// between sleeps takes no simulated time, so a control loop on this clock meets every deadline
/// exactly, however slow the machine. Share it (`Arc`) between the session's hand and what
/// simulates the world, e.g. `proprio_virtual::VirtualHandConfig::clock`.
#[derive(Debug)]
pub struct SimulatedClock {
    /// An arbitrary origin, so that the time can be an [`Instant`].
    origin: Instant,
    nanos: AtomicU64,
}

impl Default for SimulatedClock {
    fn default() -> Self {
        SimulatedClock::new()
    }
}

impl SimulatedClock {
    /// A clock at simulated time 0.
    pub fn new() -> Self {
        SimulatedClock {
            origin: Instant::now(),
            nanos: AtomicU64::new(0),
        }
    }

    /// Simulated time since the clock was made.
    pub fn elapsed(&self) -> Duration {
        Duration::from_nanos(self.nanos.load(Ordering::SeqCst))
    }

    /// Moves the clock forward by `d`.
    pub fn advance(&self, d: Duration) {
        self.nanos
            .fetch_add(d.as_nanos().min(u64::MAX as u128) as u64, Ordering::SeqCst);
    }
}

impl Clock for SimulatedClock {
    fn now(&self) -> Instant {
        self.origin + self.elapsed()
    }

    fn sleep_until(&self, deadline: Instant, stop: &AtomicBool) -> bool {
        if stop.load(Ordering::SeqCst) {
            return false;
        }
        let t = deadline.saturating_duration_since(self.origin).as_nanos();
        self.nanos
            .fetch_max(t.min(u64::MAX as u128) as u64, Ordering::SeqCst);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_time_moves_only_by_sleeping_and_never_back() {
        let c = SimulatedClock::new();
        let t0 = c.now();
        std::thread::sleep(Duration::from_millis(5));
        assert_eq!(c.now(), t0, "wall time moved the simulated clock");
        let stop = AtomicBool::new(false);
        assert!(c.sleep_until(t0 + Duration::from_millis(100), &stop));
        assert_eq!(c.elapsed(), Duration::from_millis(100));
        // a deadline in the past leaves the clock where it is
        assert!(c.sleep_until(t0 + Duration::from_millis(40), &stop));
        assert_eq!(c.elapsed(), Duration::from_millis(100));
        c.advance(Duration::from_millis(5));
        c.sleep(Duration::from_millis(20));
        assert_eq!(c.now() - t0, Duration::from_millis(125));
        // a stop: no time passes, and the sleep says so
        stop.store(true, Ordering::SeqCst);
        assert!(!c.sleep_until(t0 + Duration::from_secs(9), &stop));
        assert_eq!(c.elapsed(), Duration::from_millis(125));
    }

    #[test]
    fn real_time_sleeps_until_the_deadline_or_the_stop() {
        let stop = AtomicBool::new(false);
        let t = Instant::now() + Duration::from_millis(2);
        assert!(RealTime.sleep_until(t, &stop));
        assert!(Instant::now() >= t);
        stop.store(true, Ordering::SeqCst);
        assert!(!RealTime.sleep_until(Instant::now() + Duration::from_secs(60), &stop));
    }
}
