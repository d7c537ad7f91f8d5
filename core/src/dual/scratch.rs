//! Buffers of `f64` that are reused instead of freed: the large temporaries of the dual (the
//! row-major feature copy of each dual, the centred rows of each Hessian, about 400 KB each on
//! the gate). Freed, the allocator gave their pages back to the kernel and took them again at
//! the next one: about 60,000 page faults and a tenth of the wall time of a gate run
//! (`perf stat -e page-faults sprl train --setting gate-precision-authors --seed 1
//! --no-record`). Each thread keeps a few freed buffers and hands them out again; the values
//! written into them are the same, so no result changes.

use std::cell::RefCell;
use std::ops::{Deref, DerefMut};

/// Freed buffers kept per thread at most.
const KEPT: usize = 8;

thread_local! {
    static FREE: RefCell<Vec<Vec<f64>>> = const { RefCell::new(Vec::new()) };
}

/// A `Vec<f64>` whose allocation returns to its thread's free list when dropped, for the next
/// [`Scratch::with_capacity`] on that thread.
#[derive(Debug, Default)]
pub(super) struct Scratch(Vec<f64>);

impl Scratch {
    /// An empty buffer with room for at least `capacity` values: the smallest kept buffer that
    /// is large enough, else the largest kept one grown, else a new one.
    pub(super) fn with_capacity(capacity: usize) -> Self {
        let kept = FREE
            .try_with(|free| {
                let mut free = free.borrow_mut();
                let fit = free
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| v.capacity() >= capacity)
                    .min_by_key(|(_, v)| v.capacity())
                    .or_else(|| free.iter().enumerate().max_by_key(|(_, v)| v.capacity()))
                    .map(|(k, _)| k);
                fit.map(|k| free.swap_remove(k))
            })
            .ok()
            .flatten();
        let mut v = kept.unwrap_or_default();
        v.clear();
        v.reserve(capacity);
        Scratch(v)
    }

    /// A buffer of `len` zeros.
    pub(super) fn zeros(len: usize) -> Self {
        let mut s = Self::with_capacity(len);
        s.0.resize(len, 0.0);
        s
    }
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        let mut s = Self::with_capacity(self.0.len());
        s.0.extend_from_slice(&self.0);
        s
    }
}

impl Deref for Scratch {
    type Target = Vec<f64>;
    fn deref(&self) -> &Vec<f64> {
        &self.0
    }
}

impl DerefMut for Scratch {
    fn deref_mut(&mut self) -> &mut Vec<f64> {
        &mut self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let v = std::mem::take(&mut self.0);
        if v.capacity() == 0 {
            return;
        }
        // At thread exit the free list may be gone already: then the buffer is just freed.
        let _ = FREE.try_with(|free| {
            let mut free = free.borrow_mut();
            if free.len() < KEPT {
                free.push(v);
            } else if let Some(k) = free
                .iter()
                .enumerate()
                .min_by_key(|(_, w)| w.capacity())
                .filter(|(_, w)| w.capacity() < v.capacity())
                .map(|(k, _)| k)
            {
                free[k] = v;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_buffer_is_handed_out_again_cleared() {
        let mut a = Scratch::with_capacity(1000);
        a.extend([1.0, 2.0]);
        let ptr = a.as_ptr();
        drop(a);
        let b = Scratch::with_capacity(500);
        assert_eq!(b.as_ptr(), ptr, "the kept allocation");
        assert!(b.is_empty());
        let z = Scratch::zeros(3);
        assert_eq!(*z, vec![0.0; 3]);
    }

    #[test]
    fn the_smallest_buffer_that_fits_is_taken() {
        let small = Scratch::with_capacity(10);
        let large = Scratch::with_capacity(10_000);
        let (ps, pl) = (small.as_ptr(), large.as_ptr());
        drop(small);
        drop(large);
        assert_eq!(Scratch::with_capacity(5_000).as_ptr(), pl);
        assert_eq!(Scratch::with_capacity(5).as_ptr(), ps);
    }

    #[test]
    fn a_clone_holds_the_same_values() {
        let mut a = Scratch::with_capacity(4);
        a.extend([1.0, f64::NAN, -0.0]);
        let b = a.clone();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b.iter()) {
            assert_eq!(x.to_bits(), y.to_bits());
        }
    }
}
