//! The search queue: a 4-ary min-heap of packed `u64` entries.
//!
//! Why not `std::collections::BinaryHeap`: replanning spends most of its time in the queue
//! (profiled: sift-up and sift-down were ~60% of a weighted A* replan). A 4-ary heap is half
//! as deep, its four children share a cache line, and plain `u64` comparisons need no
//! `Reverse` wrapper. Entries are compared as integers; the planner packs an
//! order-preserving key above the node index (see `plan::pack`).

/// A min-heap of `u64` with four children per node.
///
/// ```
/// let mut h = sera_graph::queue::QuadHeap::new();
/// for x in [5, 1, 4, 2, 3] {
///     h.push(x);
/// }
/// assert_eq!((0..5).map(|_| h.pop().unwrap()).collect::<Vec<_>>(), [1, 2, 3, 4, 5]);
/// assert!(h.pop().is_none());
/// ```
#[derive(Debug, Default, Clone)]
pub struct QuadHeap {
    items: Vec<u64>,
}

impl QuadHeap {
    /// An empty heap.
    pub fn new() -> Self {
        Self::default()
    }

    /// Removes every entry, keeping the allocation.
    #[inline]
    pub fn clear(&mut self) {
        self.items.clear();
    }

    /// Entries held.
    #[inline]
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Holds no entries?
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Inserts `x`.
    #[inline]
    pub fn push(&mut self, x: u64) {
        let mut i = self.items.len();
        self.items.push(x);
        while i > 0 {
            let p = (i - 1) / 4;
            let parent = self.items[p];
            if parent <= x {
                break;
            }
            self.items[i] = parent;
            i = p;
        }
        self.items[i] = x;
    }

    /// Removes and returns the smallest entry.
    #[inline]
    pub fn pop(&mut self) -> Option<u64> {
        let last = self.items.pop()?;
        let n = self.items.len();
        if n == 0 {
            return Some(last);
        }
        let top = self.items[0];
        // Sift the former last entry down from the root.
        let mut i = 0;
        loop {
            let c = 4 * i + 1;
            if c >= n {
                break;
            }
            let end = (c + 4).min(n);
            let mut m = c;
            let mut mv = self.items[c];
            for k in c + 1..end {
                let v = self.items[k];
                if v < mv {
                    mv = v;
                    m = k;
                }
            }
            if mv >= last {
                break;
            }
            self.items[i] = mv;
            i = m;
        }
        self.items[i] = last;
        Some(top)
    }
}

#[cfg(test)]
mod tests {
    use super::QuadHeap;
    use proptest::prelude::*;

    proptest! {
        /// Popping everything returns the pushed entries in sorted order, also when pushes
        /// and pops interleave (compared with a sorted reference).
        #[test]
        fn pops_in_order(ops in proptest::collection::vec((any::<bool>(), 0u64..1000), 0..400)) {
            let mut h = QuadHeap::new();
            let mut reference: Vec<u64> = Vec::new();
            for (push, x) in ops {
                if push || reference.is_empty() {
                    h.push(x);
                    reference.push(x);
                } else {
                    reference.sort_unstable();
                    let want = reference.remove(0);
                    prop_assert_eq!(h.pop(), Some(want));
                }
                prop_assert_eq!(h.len(), reference.len());
            }
            reference.sort_unstable();
            for want in reference {
                prop_assert_eq!(h.pop(), Some(want));
            }
            prop_assert!(h.is_empty());
            prop_assert_eq!(h.pop(), None);
        }
    }
}
