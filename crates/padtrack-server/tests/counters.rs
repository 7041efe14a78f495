//! Counters that must not wrap: a client's loss count under reordering,
//! and the pipeline's queues.

// Tests: a failed set-up is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use padtrack_protocol::datagram::SequenceTracker;
use padtrack_server::queue::{DropOldestQueue, Pop};

/// A datagram that arrives late before any gap was counted (the client
/// joined in the middle, or the first datagrams were reordered) has no
/// loss to take back: the loss stays 0 instead of wrapping to 2^64 − 1.
#[test]
fn a_late_datagram_before_any_gap_leaves_the_loss_at_zero() {
    let mut t = SequenceTracker::default();
    t.observe(5);
    t.observe(3);
    assert_eq!(t.lost, 0);
    assert_eq!(t.reordered, 1);
    t.observe(4);
    assert_eq!(t.lost, 0);
}

/// The same late datagram twice: it took back its gap once; the second
/// copy cannot take back another.
#[test]
fn a_late_datagram_seen_twice_cannot_make_the_loss_wrap() {
    let mut t = SequenceTracker::default();
    for seq in [0, 2, 1, 1, 1] {
        t.observe(seq);
    }
    assert_eq!(t.lost, 0);
    // Sums of gaps are bounded by the sequence span: a jump to the top of
    // the range and back does not overflow (tests run with overflow checks).
    t.observe(u64::MAX);
    for seq in 3..10 {
        t.observe(seq);
    }
    assert!(t.lost < u64::MAX);
}

/// Items pushed after close are dropped and counted, so producer counts
/// still add up.
#[test]
fn a_closed_queue_counts_what_it_refuses() {
    let q = DropOldestQueue::new(2);
    for i in 0..5 {
        q.push(i);
    }
    q.close();
    assert!(q.push(99));
    let mut taken = 0;
    while let Pop::Item(_) = q.pop_timeout(Duration::ZERO) {
        taken += 1;
    }
    assert_eq!(taken + q.dropped(), 6);
}
