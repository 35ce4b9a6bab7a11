//! The timed commands of a runner: what the session asked to be given back later (an action's completion, a
//! gesture's next step, a retry, a countdown's go), in time order and, at equal times, in the order asked.
//! One queue for the headless and the live runner, and the one handling of the notices they share.

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::time::Duration;

use crate::run::driver::RETRY_EVERY;
use crate::session::{Command, Notice};

struct Entry {
    at: Duration,
    seq: u64,
    command: Command,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        (self.at, self.seq) == (other.at, other.seq)
    }
}

impl Eq for Entry {}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.at, self.seq).cmp(&(other.at, other.seq))
    }
}

/// Commands due at given times of the session's clock.
#[derive(Default)]
pub struct TimedQueue {
    heap: BinaryHeap<Reverse<Entry>>,
    seq: u64,
    /// A retry of the lost parts is queued: one at a time.
    retry_pending: bool,
}

impl TimedQueue {
    pub fn push(&mut self, at: Duration, command: Command) {
        self.heap.push(Reverse(Entry {
            at,
            seq: self.seq,
            command,
        }));
        self.seq += 1;
    }

    /// When the next command is due.
    pub fn next_at(&self) -> Option<Duration> {
        self.heap.peek().map(|Reverse(e)| e.at)
    }

    /// The next command and when it is due, whether or not it is due yet.
    pub fn pop_next(&mut self) -> Option<(Duration, Command)> {
        let Reverse(e) = self.heap.pop()?;
        if e.command == Command::RetryParts {
            self.retry_pending = false;
        }
        Some((e.at, e.command))
    }

    /// The next command if it is due at `now`.
    pub fn pop_due(&mut self, now: Duration) -> Option<Command> {
        if self.next_at()? > now {
            return None;
        }
        self.pop_next().map(|(_, c)| c)
    }

    pub fn len(&self) -> usize {
        self.heap.len()
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// What every runner does with a notice: an `After` is queued, and a lost part gets one retry queued at a
    /// time. Returns false for the notices each runner handles its own way (supervision, a press awaited).
    pub fn take_notice(&mut self, now: Duration, notice: &Notice) -> bool {
        match notice {
            Notice::After { delay, command } => {
                self.push(now.saturating_add(*delay), command.clone());
                true
            }
            Notice::PartLost { .. } => {
                if !self.retry_pending {
                    self.retry_pending = true;
                    self.push(now.saturating_add(RETRY_EVERY), Command::RetryParts);
                }
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn commands_come_in_time_order_and_equal_times_in_the_order_asked() {
        let mut q = TimedQueue::default();
        q.push(ms(30), Command::Undo);
        q.push(ms(10), Command::Stop);
        q.push(ms(10), Command::CheckParts);
        assert_eq!(q.next_at(), Some(ms(10)));
        assert_eq!(q.pop_due(ms(5)), None);
        assert_eq!(q.pop_due(ms(10)), Some(Command::Stop));
        assert_eq!(q.pop_due(ms(10)), Some(Command::CheckParts));
        assert_eq!(q.pop_next(), Some((ms(30), Command::Undo)));
        assert!(q.is_empty());
    }

    #[test]
    fn a_lost_part_gets_one_retry_at_a_time() {
        let mut q = TimedQueue::default();
        let lost = Notice::PartLost {
            part: crate::session::Part::Robot,
            reason: "unplugged".into(),
        };
        assert!(q.take_notice(ms(0), &lost));
        assert!(q.take_notice(ms(1), &lost));
        assert_eq!(q.len(), 1);
        assert_eq!(q.pop_next(), Some((RETRY_EVERY, Command::RetryParts)));
        // the retry was given: the next loss queues another
        assert!(q.take_notice(ms(300), &lost));
        assert_eq!(q.len(), 1);
        assert!(!q.take_notice(ms(0), &Notice::AwaitingSwap));
    }
}
