//! A bounded queue between the tracking thread and a slow consumer (a file, a browser).
//!
//! The producer never waits: when the queue is full, the OLDEST pending item is dropped and
//! counted, so a stalled consumer costs stale output, never input. The consumer waits with a
//! timeout so it can notice shutdown.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

/// What [`DropOldest::pop_timeout`] found.
#[derive(Debug, PartialEq, Eq)]
pub enum Pop<T> {
    /// The oldest pending item.
    Item(T),
    /// Nothing arrived within the timeout.
    Empty,
    /// The queue was closed and is drained.
    Closed,
}

struct State<T> {
    /// Items with their sizes in bytes.
    items: VecDeque<(T, usize)>,
    bytes: usize,
    closed: bool,
}

/// A bounded multi-producer queue that drops its oldest item when full: more than its item
/// capacity, or more than its byte budget (for items pushed with their size,
/// [`DropOldest::push_sized`]).
pub struct DropOldest<T> {
    state: Mutex<State<T>>,
    ready: Condvar,
    capacity: usize,
    max_bytes: usize,
    /// Wake a waiting consumer on push (false: the consumer polls; the producer never makes a
    /// system call).
    wake: bool,
    pushed: AtomicU64,
    dropped: AtomicU64,
}

impl<T> DropOldest<T> {
    /// A queue holding at most `capacity` items (at least 1).
    pub fn new(capacity: usize) -> DropOldest<T> {
        DropOldest::with_bytes(capacity, usize::MAX)
    }

    /// A queue whose consumer polls: a push never wakes it (it finds the item when its
    /// [`pop_timeout`](Self::pop_timeout) times out), so the producer costs no system call,
    /// whatever the number of consumers. [`close`](Self::close) still wakes it at once.
    pub fn polled(capacity: usize) -> DropOldest<T> {
        DropOldest { wake: false, ..DropOldest::new(capacity) }
    }

    /// A queue holding at most `capacity` items and at most `max_bytes` bytes of sized items
    /// (one item is always kept, whatever its size).
    pub fn with_bytes(capacity: usize, max_bytes: usize) -> DropOldest<T> {
        let capacity = capacity.max(1);
        DropOldest {
            state: Mutex::new(State { items: VecDeque::with_capacity(capacity.min(4096)), bytes: 0, closed: false }),
            ready: Condvar::new(),
            capacity,
            max_bytes,
            wake: true,
            pushed: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // A consumer that panicked must not take the producer down with it.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Appends an item without ever blocking on the consumer. Returns false when the oldest
    /// pending item had to be dropped to make room. After [`close`](Self::close) the item is
    /// dropped (and counted).
    pub fn push(&self, item: T) -> bool {
        self.push_sized(item, 0)
    }

    /// [`push`](Self::push) of an item of `bytes` bytes, counted against the byte budget.
    pub fn push_sized(&self, item: T, bytes: usize) -> bool {
        self.pushed.fetch_add(1, Ordering::Relaxed);
        let mut s = self.lock();
        if s.closed {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let mut kept_all = true;
        // A consumer waits only on an empty queue: waking it costs a system call, so only then.
        let was_empty = s.items.is_empty();
        while !s.items.is_empty() && (s.items.len() >= self.capacity || s.bytes.saturating_add(bytes) > self.max_bytes) {
            if let Some((_, b)) = s.items.pop_front() {
                s.bytes -= b;
            }
            self.dropped.fetch_add(1, Ordering::Relaxed);
            kept_all = false;
        }
        s.bytes += bytes;
        s.items.push_back((item, bytes));
        drop(s);
        if was_empty && self.wake {
            self.ready.notify_one();
        }
        kept_all
    }

    /// Takes the oldest item, waiting at most `timeout` for one.
    pub fn pop_timeout(&self, timeout: Duration) -> Pop<T> {
        let mut s = self.lock();
        if s.items.is_empty() && !s.closed {
            s = self.ready.wait_timeout(s, timeout).unwrap_or_else(PoisonError::into_inner).0;
        }
        match s.items.pop_front() {
            Some((item, bytes)) => {
                s.bytes -= bytes;
                Pop::Item(item)
            }
            None if s.closed => Pop::Closed,
            None => Pop::Empty,
        }
    }

    /// No more items will be accepted; the consumer drains what is pending, then sees `Closed`.
    pub fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }

    /// Items pending now.
    pub fn len(&self) -> usize {
        self.lock().items.len()
    }

    /// Bytes of sized items pending now.
    pub fn bytes(&self) -> usize {
        self.lock().bytes
    }

    /// True when nothing is pending.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Items offered so far.
    pub fn pushed(&self) -> u64 {
        self.pushed.load(Ordering::Relaxed)
    }

    /// Items dropped so far (oldest ones for a slow consumer, or offered after close).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// The most items kept at once.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn a_full_queue_drops_the_oldest_and_counts() {
        let q = DropOldest::new(3);
        for i in 0..5 {
            q.push(i);
        }
        assert_eq!((q.pushed(), q.dropped(), q.len()), (5, 2, 3));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(2));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(3));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item(4));
        assert_eq!(q.pop_timeout(Duration::from_millis(1)), Pop::Empty);
    }

    #[test]
    fn the_byte_budget_drops_the_oldest_too() {
        let q = DropOldest::with_bytes(100, 10);
        q.push_sized("a", 4);
        q.push_sized("b", 4);
        assert!(!q.push_sized("c", 4), "a is dropped for c");
        assert_eq!((q.len(), q.bytes(), q.dropped()), (2, 8, 1));
        // One item bigger than the budget is kept alone.
        q.push_sized("big", 50);
        assert_eq!((q.len(), q.bytes(), q.dropped()), (1, 50, 3));
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item("big"));
        assert_eq!(q.bytes(), 0);
    }

    #[test]
    fn close_drains_then_reports_closed_and_refuses_new_items() {
        let q = DropOldest::new(4);
        q.push("a");
        q.close();
        assert!(!q.push("b"));
        assert_eq!(q.dropped(), 1);
        assert_eq!(q.pop_timeout(Duration::ZERO), Pop::Item("a"));
        assert_eq!(q.pop_timeout(Duration::from_secs(5)), Pop::Closed);
    }

    /// A consumer that never reads does not slow the producer: 100 000 pushes into a queue of 8
    /// keep the 8 newest and count the rest as dropped.
    #[test]
    fn a_stalled_consumer_never_blocks_the_producer() {
        let q = Arc::new(DropOldest::new(8));
        let producer = {
            let q = Arc::clone(&q);
            std::thread::spawn(move || (0..100_000u32).for_each(|i| {
                q.push(i);
            }))
        };
        producer.join().unwrap();
        assert_eq!(q.dropped(), 100_000 - 8);
        let mut got = Vec::new();
        while let Pop::Item(i) = q.pop_timeout(Duration::ZERO) {
            got.push(i);
        }
        assert_eq!(got, (100_000 - 8..100_000).collect::<Vec<_>>());
    }

    #[test]
    fn a_waiting_consumer_wakes_for_a_new_item() {
        let q = Arc::new(DropOldest::new(2));
        let consumer = {
            let q = Arc::clone(&q);
            std::thread::spawn(move || q.pop_timeout(Duration::from_secs(30)))
        };
        std::thread::sleep(Duration::from_millis(20));
        q.push(7u8);
        assert_eq!(consumer.join().unwrap(), Pop::Item(7));
    }
}
