//! Search states as bitsets over all facts (basic then derived), stored in one arena. Two
//! states are the same when their basic facts are: derived facts are a function of them.

use crate::task::FactId;

#[derive(Clone, Copy, Debug)]
pub struct Layout {
    pub n_basic: usize,
    pub n_facts: usize,
    pub words: usize,
    /// Words fully covered by basic facts, and the mask of basic bits in the next word.
    full_basic_words: usize,
    tail_mask: u64,
}

impl Layout {
    pub fn new(n_basic: usize, n_facts: usize) -> Self {
        Layout {
            n_basic,
            n_facts,
            words: n_facts.div_ceil(64).max(1),
            full_basic_words: n_basic / 64,
            tail_mask: (1u64 << (n_basic % 64)) - 1,
        }
    }

    #[inline]
    pub fn get(bits: &[u64], f: FactId) -> bool {
        bits[(f >> 6) as usize] >> (f & 63) & 1 == 1
    }

    #[inline]
    pub fn set(bits: &mut [u64], f: FactId) {
        bits[(f >> 6) as usize] |= 1 << (f & 63);
    }

    #[inline]
    pub fn clear(bits: &mut [u64], f: FactId) {
        bits[(f >> 6) as usize] &= !(1 << (f & 63));
    }

    /// Clears every derived fact.
    pub fn clear_derived(&self, bits: &mut [u64]) {
        if self.full_basic_words < self.words {
            bits[self.full_basic_words] &= self.tail_mask;
            bits[self.full_basic_words + 1..].iter_mut().for_each(|w| *w = 0);
        }
    }

    fn hash_basic(&self, bits: &[u64]) -> u64 {
        let mut h: u64 = 0x9e37_79b9_7f4a_7c15;
        for &w in &bits[..self.full_basic_words] {
            h = (h.rotate_left(5) ^ w).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
        if self.full_basic_words < self.words {
            h = (h.rotate_left(5) ^ (bits[self.full_basic_words] & self.tail_mask))
                .wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
        h ^ (h >> 29)
    }

    fn eq_basic(&self, a: &[u64], b: &[u64]) -> bool {
        a[..self.full_basic_words] == b[..self.full_basic_words]
            && (self.full_basic_words >= self.words
                || (a[self.full_basic_words] ^ b[self.full_basic_words]) & self.tail_mask == 0)
    }
}

pub type StateId = u32;

/// Interns states: an arena of bitsets and an open-addressing table over their basic facts.
pub struct StateRegistry {
    pub layout: Layout,
    arena: Vec<u64>,
    table: Vec<StateId>,
    len: usize,
}

const EMPTY: StateId = StateId::MAX;

impl StateRegistry {
    pub fn new(layout: Layout) -> Self {
        StateRegistry { layout, arena: Vec::new(), table: vec![EMPTY; 1024], len: 0 }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn get(&self, id: StateId) -> &[u64] {
        let w = self.layout.words;
        &self.arena[id as usize * w..(id as usize + 1) * w]
    }

    /// The id of `bits`, adding it if new; the flag says whether it was new.
    pub fn insert(&mut self, bits: &[u64]) -> (StateId, bool) {
        if (self.len + 1) * 4 > self.table.len() * 3 {
            self.grow();
        }
        let mask = self.table.len() - 1;
        let mut i = self.layout.hash_basic(bits) as usize & mask;
        loop {
            let id = self.table[i];
            if id == EMPTY {
                let new = self.len as StateId;
                self.arena.extend_from_slice(bits);
                self.table[i] = new;
                self.len += 1;
                return (new, true);
            }
            if self.layout.eq_basic(self.get(id), bits) {
                return (id, false);
            }
            i = (i + 1) & mask;
        }
    }

    fn grow(&mut self) {
        let mut table = vec![EMPTY; self.table.len() * 2];
        let mask = table.len() - 1;
        for id in 0..self.len as StateId {
            let mut i = self.layout.hash_basic(self.get(id)) as usize & mask;
            while table[i] != EMPTY {
                i = (i + 1) & mask;
            }
            table[i] = id;
        }
        self.table = table;
    }

    /// Approximate bytes held.
    pub fn memory(&self) -> usize {
        self.arena.len() * 8 + self.table.len() * 4
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_are_identified_by_basic_facts() {
        let layout = Layout::new(70, 100);
        let mut reg = StateRegistry::new(layout);
        let mut a = vec![0u64; layout.words];
        Layout::set(&mut a, 3);
        Layout::set(&mut a, 69);
        let mut b = a.clone();
        Layout::set(&mut b, 80); // derived bit differs only
        let (ia, new_a) = reg.insert(&a);
        let (ib, new_b) = reg.insert(&b);
        assert!(new_a && !new_b);
        assert_eq!(ia, ib);
        Layout::clear(&mut b, 69);
        assert!(reg.insert(&b).1);
        layout.clear_derived(&mut a);
        Layout::set(&mut a, 99);
        layout.clear_derived(&mut a);
        assert!(Layout::get(&a, 69) && !Layout::get(&a, 99));
        for i in 0..5000u32 {
            let mut s = vec![0u64; layout.words];
            s[0] = i as u64;
            reg.insert(&s);
        }
        assert!(reg.len() >= 5000);
    }
}
