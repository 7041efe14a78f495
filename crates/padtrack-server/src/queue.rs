//! A bounded queue that drops the oldest item when full: the hand-off
//! between pipeline stages. A stage that falls behind loses stale frames
//! (counted) instead of queueing without bound or stalling its producer.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// What [`DropOldestQueue::pop_timeout`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Pop<T> {
    /// The oldest item queued.
    Item(T),
    /// Nothing arrived within the time-out.
    Empty,
    /// The queue was closed and is drained.
    Closed,
}

#[derive(Debug)]
struct State<T> {
    items: VecDeque<T>,
    closed: bool,
    dropped: u64,
}

/// Bounded multi-producer, multi-consumer queue with drop-oldest overflow.
#[derive(Debug)]
pub struct DropOldestQueue<T> {
    capacity: usize,
    state: Mutex<State<T>>,
    ready: Condvar,
}

impl<T> DropOldestQueue<T> {
    /// A queue holding at most `capacity` items (at least one).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            state: Mutex::new(State {
                items: VecDeque::with_capacity(capacity.max(1)),
                closed: false,
                dropped: 0,
            }),
            ready: Condvar::new(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State<T>> {
        // A panicking holder cannot leave the deque inconsistent: take it.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Adds an item; returns true when the oldest item was dropped for it.
    /// Items pushed after `close` are dropped.
    pub fn push(&self, item: T) -> bool {
        let mut state = self.lock();
        if state.closed {
            state.dropped += 1;
            return true;
        }
        let dropped = if state.items.len() >= self.capacity {
            state.items.pop_front();
            state.dropped += 1;
            true
        } else {
            false
        };
        state.items.push_back(item);
        drop(state);
        self.ready.notify_one();
        dropped
    }

    /// Takes the oldest item, waiting up to `timeout`.
    pub fn pop_timeout(&self, timeout: Duration) -> Pop<T> {
        let deadline = std::time::Instant::now() + timeout;
        let mut state = self.lock();
        loop {
            if let Some(item) = state.items.pop_front() {
                return Pop::Item(item);
            }
            if state.closed {
                return Pop::Closed;
            }
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Pop::Empty;
            }
            state = match self.ready.wait_timeout(state, left) {
                Ok((s, _)) => s,
                Err(p) => p.into_inner().0,
            };
        }
    }

    /// No more items will come; consumers drain what is left.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// Items dropped so far.
    pub fn dropped(&self) -> u64 {
        self.lock().dropped
    }

    /// Items queued now.
    pub fn len(&self) -> usize {
        self.lock().items.len()
    }

    /// Whether nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn full_queue_drops_the_oldest() {
        let q = DropOldestQueue::new(2);
        assert!(!q.push(1));
        assert!(!q.push(2));
        assert!(q.push(3));
        assert_eq!(q.dropped(), 1);
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(2));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(3));
        assert_eq!(q.pop_timeout(Duration::from_millis(1)), Pop::Empty);
        q.close();
        assert_eq!(q.pop_timeout(Duration::from_secs(1)), Pop::Closed);
    }

    #[test]
    fn consumer_wakes_on_push_from_another_thread() {
        let q = Arc::new(DropOldestQueue::new(4));
        let producer = {
            let q = Arc::clone(&q);
            std::thread::spawn(move || {
                for i in 0..100 {
                    q.push(i);
                }
                q.close();
            })
        };
        let mut got = Vec::new();
        loop {
            match q.pop_timeout(Duration::from_secs(5)) {
                Pop::Item(i) => got.push(i),
                Pop::Closed => break,
                Pop::Empty => panic!("producer stalled"),
            }
        }
        producer.join().unwrap();
        assert_eq!(got.len() as u64 + q.dropped(), 100);
        assert!(got.windows(2).all(|w| w[0] < w[1]), "order kept");
    }
}
