//! A fixed-capacity ring buffer that never loses an element silently.
//!
//! Every buffer of the streaming estimators is a [`Ring`]: sliding windows (the SG window of the
//! increments), queues between stages (AS samples waiting for the integration, pieces waiting to be
//! integrated, estimates waiting to be read). `N` is the storage size fixed at compile time; the
//! usable capacity may be set lower at construction (an SG window of 17 in storage for 33).
//!
//! Two ways in: [`Ring::push`] for a **queue**, where a full ring is a fault — the oldest element is
//! dropped and *counted* ([`Ring::dropped`]), so the caller can report it; and [`Ring::slide`] for a
//! **sliding window**, where evicting the oldest element is the purpose and is not a loss.
//! Elements are addressed from the oldest ([`Ring::get`]) or by their absolute push index
//! ([`Ring::get_abs`]: the n-th element ever pushed, while it is still held).

/// A ring buffer of at most `capacity() ≤ N` elements of `T`.
#[derive(Clone, Copy, Debug)]
pub struct Ring<T: Copy, const N: usize> {
    buf: [Option<T>; N],
    head: usize,
    len: usize,
    cap: usize,
    pushed: u64,
    dropped: u64,
}

impl<T: Copy, const N: usize> Default for Ring<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy, const N: usize> Ring<T, N> {
    /// An empty ring using all `N` slots.
    #[must_use]
    pub const fn new() -> Self {
        Self::with_capacity(N)
    }

    /// An empty ring holding at most `cap` elements (clamped to `1..=N`).
    #[must_use]
    pub const fn with_capacity(cap: usize) -> Self {
        let cap = if cap == 0 {
            1
        } else if cap > N {
            N
        } else {
            cap
        };
        Self { buf: [None; N], head: 0, len: 0, cap, pushed: 0, dropped: 0 }
    }

    /// Elements held.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.len
    }

    /// True when no element is held.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when the next [`Ring::push`] would drop an element.
    #[must_use]
    pub const fn is_full(&self) -> bool {
        self.len == self.cap
    }

    /// The usable capacity.
    #[must_use]
    pub const fn capacity(&self) -> usize {
        self.cap
    }

    /// Elements ever pushed (the absolute index the next one will get).
    #[must_use]
    pub const fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Elements lost because a queue was full (never counts [`Ring::slide`] evictions).
    #[must_use]
    pub const fn dropped(&self) -> u64 {
        self.dropped
    }

    fn slot(&self, i: usize) -> usize {
        // head < cap and i < cap: one conditional subtraction instead of a division.
        let j = self.head + i;
        if j >= self.cap {
            j - self.cap
        } else {
            j
        }
    }

    /// Appends `x`; when full the *oldest* element is dropped, counted, and returned.
    pub fn push(&mut self, x: T) -> Option<T> {
        let lost = if self.is_full() { self.pop() } else { None };
        if lost.is_some() {
            self.dropped += 1;
        }
        self.append(x);
        lost
    }

    /// Appends `x` to a sliding window: when full the oldest element is evicted (not a loss).
    pub fn slide(&mut self, x: T) {
        if self.is_full() {
            let _ = self.pop();
        }
        self.append(x);
    }

    fn append(&mut self, x: T) {
        let idx = self.slot(self.len);
        if let Some(s) = self.buf.get_mut(idx) {
            *s = Some(x);
        }
        self.len += 1;
        self.pushed += 1;
    }

    /// Removes and returns the oldest element.
    pub fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        let x = self.buf.get_mut(self.head).and_then(Option::take);
        self.head = if self.head + 1 == self.cap { 0 } else { self.head + 1 };
        self.len -= 1;
        x
    }

    /// The oldest element.
    #[must_use]
    pub fn front(&self) -> Option<&T> {
        self.get(0)
    }

    /// The `i`-th element from the oldest.
    #[must_use]
    pub fn get(&self, i: usize) -> Option<&T> {
        if i >= self.len {
            return None;
        }
        self.buf.get(self.slot(i)).and_then(Option::as_ref)
    }

    /// The element pushed as number `n` (0-based over the ring's life), while it is still held.
    #[must_use]
    pub fn get_abs(&self, n: u64) -> Option<&T> {
        let first = self.pushed - self.len as u64;
        if n < first {
            return None;
        }
        usize::try_from(n - first).ok().and_then(|i| self.get(i))
    }

    /// Empties the ring (the drop count and the absolute index are kept).
    pub fn clear(&mut self) {
        while self.pop().is_some() {}
    }

    /// Empties the ring and restarts the absolute index at 0 (the drop count is kept).
    pub fn restart(&mut self) {
        self.clear();
        self.head = 0;
        self.pushed = 0;
    }

    /// Keeps only the elements for which `keep` is true, in order; returns how many were removed.
    pub fn retain(&mut self, mut keep: impl FnMut(&T) -> bool) -> usize {
        let n = self.len;
        let mut removed = 0;
        for _ in 0..n {
            if let Some(x) = self.pop() {
                if keep(&x) {
                    self.append(x);
                    self.pushed -= 1;
                } else {
                    removed += 1;
                }
            }
        }
        removed
    }

    /// The elements from the oldest.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        (0..self.len).filter_map(move |i| self.get(i))
    }
}
