//! Open lists: FIFO buckets keyed by a small integer, and FD's boosted alternation between a
//! regular and a preferred-operators list.

use std::collections::VecDeque;

/// Entries keyed by an integer, popped lowest key first, first-in first-out within a key.
pub(crate) struct BucketOpen<T> {
    buckets: Vec<VecDeque<T>>,
    min: usize,
    len: usize,
}

impl<T> BucketOpen<T> {
    pub fn new() -> Self {
        BucketOpen { buckets: Vec::new(), min: 0, len: 0 }
    }

    pub fn push(&mut self, key: u32, item: T) {
        let k = key as usize;
        if k >= self.buckets.len() {
            self.buckets.resize_with(k + 1, VecDeque::new);
        }
        self.buckets[k].push_back(item);
        self.min = self.min.min(k);
        self.len += 1;
    }

    pub fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        while self.buckets[self.min].is_empty() {
            self.min += 1;
        }
        self.len -= 1;
        self.buckets[self.min].pop_front()
    }
}

/// Two lists, regular and preferred, each with a priority; pops from the list with the lower
/// priority and raises it. Progress boosts the preferred list by `BOOST`.
pub(crate) struct Alternation<T> {
    pub regular: BucketOpen<T>,
    pub preferred: BucketOpen<T>,
    prio: [i64; 2],
    use_preferred: bool,
}

/// Fast Downward's default boost for preferred-operator lists.
pub(crate) const BOOST: i64 = 1000;

impl<T> Alternation<T> {
    pub fn new(use_preferred: bool) -> Self {
        Alternation { regular: BucketOpen::new(), preferred: BucketOpen::new(), prio: [0, 0], use_preferred }
    }

    pub fn boost(&mut self) {
        if self.use_preferred {
            self.prio[1] -= BOOST;
        }
    }

    pub fn pop(&mut self) -> Option<T> {
        if !self.use_preferred {
            return self.regular.pop();
        }
        let first = if self.prio[1] < self.prio[0] { 1 } else { 0 };
        for which in [first, 1 - first] {
            let list = if which == 0 { &mut self.regular } else { &mut self.preferred };
            if let Some(x) = list.pop() {
                self.prio[which] += 1;
                return Some(x);
            }
        }
        None
    }
}
