//! When a player must wait for acknowledgments so that a reliable keep-last writer never
//! replaces a sample that a matched reader has not yet acknowledged.
//!
//! A reliable writer with history keep-last `N` holds its last `N` samples for repair; the
//! `N + 1`-th replaces the oldest, and a reader that had not yet received it never will (the
//! writer sends a GAP). Recorded at the live graph's pace, the reader keeps up; replayed faster,
//! or to a slow reader (an rclpy subscriber under load), it may not. So the player counts the
//! samples written since every matched reader last acknowledged everything, and waits for
//! their acknowledgments before the sample that would replace one of them. Best-effort and
//! keep-all writers need no pacing: the first promise no delivery, the second blocks by itself
//! when its window is full.

use ros2_client::QosProfile;
use ros2_client::qos::{History, Reliability};

/// The samples a writer holds that are not known to be acknowledged, against its history.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AckWindow {
    /// The history depth of a reliable keep-last writer; `None`: no pacing.
    capacity: Option<usize>,
    /// Samples written since everything was last acknowledged.
    unacknowledged: usize,
}

impl AckWindow {
    /// The window of a writer with `qos`.
    pub fn for_qos(qos: &QosProfile) -> AckWindow {
        let capacity = match (&qos.reliability, &qos.history) {
            (Reliability::Reliable { .. }, History::KeepLast { depth }) => Some((*depth).max(1)),
            _ => None,
        };
        AckWindow {
            capacity,
            unacknowledged: 0,
        }
    }

    /// Whether the next sample would replace one not yet acknowledged: wait first.
    pub fn must_wait(&self) -> bool {
        self.capacity.is_some_and(|c| self.unacknowledged >= c)
    }

    /// A sample was written.
    pub fn published(&mut self) {
        self.unacknowledged += 1;
    }

    /// Every matched reader acknowledged everything written so far.
    pub fn acknowledged(&mut self) {
        self.unacknowledged = 0;
    }

    /// No more pacing (the readers did not acknowledge in time: waiting again for each sample
    /// would stall the replay on a reader that is gone).
    pub fn give_up(&mut self) {
        self.capacity = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::qos::WhenFull;
    use std::time::Duration;

    fn qos(reliable: bool, history: History) -> QosProfile {
        let reliability = if reliable {
            Reliability::Reliable {
                when_full: WhenFull::Wait(Duration::from_millis(100)),
            }
        } else {
            Reliability::BestEffort
        };
        QosProfile::publisher_default()
            .reliability(reliability)
            .history(history)
    }

    #[test]
    fn a_keep_last_one_writer_waits_before_every_sample_but_the_first() {
        let mut w = AckWindow::for_qos(&qos(true, History::KeepLast { depth: 1 }));
        assert!(!w.must_wait());
        w.published();
        assert!(w.must_wait());
        w.acknowledged();
        assert!(!w.must_wait());
    }

    #[test]
    fn a_keep_last_n_writer_waits_before_the_sample_that_would_replace_the_oldest() {
        let mut w = AckWindow::for_qos(&qos(true, History::KeepLast { depth: 3 }));
        for _ in 0..3 {
            assert!(!w.must_wait());
            w.published();
        }
        assert!(w.must_wait());
        w.give_up();
        assert!(!w.must_wait());
    }

    #[test]
    fn best_effort_and_keep_all_writers_are_not_paced() {
        for q in [
            qos(false, History::KeepLast { depth: 1 }),
            qos(true, History::KeepAll),
        ] {
            let mut w = AckWindow::for_qos(&q);
            for _ in 0..10 {
                w.published();
            }
            assert!(!w.must_wait(), "{q:?}");
        }
    }
}
