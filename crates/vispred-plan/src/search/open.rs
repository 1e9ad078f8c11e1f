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
        self.seek_min()?;
        self.len -= 1;
        self.buckets[self.min].pop_front()
    }

    /// Takes one item out of the first entry, which stays queued until `take` says it is used
    /// up (an entry may stand for a run of items with the same key, in order).
    pub fn pop_from_front<R>(&mut self, take: &mut impl FnMut(&mut T) -> (R, bool)) -> Option<R> {
        self.seek_min()?;
        let bucket = &mut self.buckets[self.min];
        let (item, used_up) = take(bucket.front_mut()?);
        if used_up {
            bucket.pop_front();
            self.len -= 1;
        }
        Some(item)
    }

    /// Moves `min` to the first non-empty bucket; `None` when there is none.
    fn seek_min(&mut self) -> Option<()> {
        if self.len == 0 {
            return None;
        }
        while self.buckets[self.min].is_empty() {
            self.min += 1;
        }
        Some(())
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
        self.pick(|list, _| list.pop())
    }

    /// As `pop`, for lists whose entries are runs (see `BucketOpen::pop_from_front`); `take`
    /// is told which list the entry is in (`true`: preferred).
    pub fn pop_from_front<R>(&mut self, mut take: impl FnMut(&mut T, bool) -> (R, bool)) -> Option<R> {
        self.pick(|list, preferred| list.pop_from_front(&mut |x: &mut T| take(x, preferred)))
    }

    /// Pops with `pop_list` from the list whose turn it is, or from the other when that one
    /// is empty, and charges the list popped from.
    fn pick<R>(&mut self, mut pop_list: impl FnMut(&mut BucketOpen<T>, bool) -> Option<R>) -> Option<R> {
        if !self.use_preferred {
            return pop_list(&mut self.regular, false);
        }
        let first = if self.prio[1] < self.prio[0] { 1 } else { 0 };
        for which in [first, 1 - first] {
            let popped =
                if which == 0 { pop_list(&mut self.regular, false) } else { pop_list(&mut self.preferred, true) };
            if popped.is_some() {
                self.prio[which] += 1;
                return popped;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A run of `n` items `(id, 0..n)`, popped one at a time.
    struct Run {
        id: u32,
        next: u32,
        n: u32,
    }

    #[derive(Clone, Debug)]
    enum Op {
        Push { preferred: bool, key: u32, n: u32 },
        Pop,
        Boost,
    }

    fn op() -> impl Strategy<Value = Op> {
        prop_oneof![
            (any::<bool>(), 0u32..4, 1u32..4).prop_map(|(preferred, key, n)| Op::Push { preferred, key, n }),
            Just(Op::Pop),
            Just(Op::Boost),
        ]
    }

    proptest! {
        /// Queuing a run as one entry pops the same items in the same order as queuing each
        /// of its items, whatever the interleaving of pushes, pops and boosts.
        #[test]
        fn a_run_pops_as_its_items_would(ops in proptest::collection::vec(op(), 0..60)) {
            let mut items: Alternation<(u32, u32)> = Alternation::new(true);
            let mut runs: Alternation<Run> = Alternation::new(true);
            let (mut from_items, mut from_runs) = (Vec::new(), Vec::new());
            for (id, op) in ops.iter().enumerate() {
                match *op {
                    Op::Push { preferred, key, n } => {
                        let id = id as u32;
                        for i in 0..n {
                            if preferred { items.preferred.push(key, (id, i)) } else { items.regular.push(key, (id, i)) }
                        }
                        let run = Run { id, next: 0, n };
                        if preferred { runs.preferred.push(key, run) } else { runs.regular.push(key, run) }
                    }
                    Op::Pop => {
                        from_items.push(items.pop());
                        from_runs.push(runs.pop_from_front(|r, _| {
                            r.next += 1;
                            ((r.id, r.next - 1), r.next == r.n)
                        }));
                    }
                    Op::Boost => {
                        items.boost();
                        runs.boost();
                    }
                }
            }
            prop_assert_eq!(from_items, from_runs);
        }
    }
}
