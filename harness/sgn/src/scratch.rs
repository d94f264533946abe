//! Reused f32 buffers for the training step ([`crate::backprop`]) and the inference
//! forwards ([`crate::fast`], [`crate::mlp3`]).
//!
//! Why: a training step at batch 512 allocates tens of MB of tape and gradient
//! buffers, and `vec![0.0; n]` on memory the allocator hands back from the step before
//! has to be cleared first: that clearing was 6.5 % of a training run's samples, for
//! buffers that the step then overwrites in full anyway. A [`Buf`] comes from a
//! per-thread pool of the buffers earlier steps dropped, with whatever values they held;
//! only [`Buf::zeroed`] clears. What is computed does not change: every buffer taken with
//! [`Buf::overwritten`] is written in full before it is read (the trained models keep
//! their bits, `tests::training_steps_keep_their_bits_with_reused_buffers`).

use std::cell::RefCell;
use std::ops::{Deref, DerefMut};

/// Buffers kept for reuse per thread; one training step holds a few dozen at once.
const POOL_BUFFERS: usize = 64;

thread_local! {
    static POOL: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// An f32 buffer that goes back to its thread's pool when dropped.
#[derive(Debug, Default)]
pub(crate) struct Buf(Vec<f32>);

impl Buf {
    /// `len` values that the caller overwrites, every one, before reading any: their
    /// contents on arrival are what an earlier user left.
    pub(crate) fn overwritten(len: usize) -> Self {
        let mut v = POOL
            .try_with(|pool| best_fit(&mut pool.borrow_mut(), len))
            .ok()
            .flatten()
            // Some slack, so that the next batch's slightly larger graphs still fit.
            .unwrap_or_else(|| Vec::with_capacity(len + len / 8));
        if v.len() >= len {
            v.truncate(len);
        } else {
            v.resize(len, 0.0);
        }
        Buf(v)
    }

    /// `len` zeros.
    pub(crate) fn zeroed(len: usize) -> Self {
        let mut b = Self::overwritten(len);
        b.fill(0.0);
        b
    }
}

/// The pooled buffer with the smallest capacity that holds `len` values, if any.
fn best_fit(pool: &mut Vec<Vec<f32>>, len: usize) -> Option<Vec<f32>> {
    let best = pool
        .iter()
        .enumerate()
        .filter(|(_, v)| v.capacity() >= len)
        .min_by_key(|(_, v)| v.capacity())
        .map(|(i, _)| i)?;
    Some(pool.swap_remove(best))
}

impl From<Vec<f32>> for Buf {
    fn from(v: Vec<f32>) -> Self {
        Buf(v)
    }
}

impl Clone for Buf {
    fn clone(&self) -> Self {
        let mut b = Self::overwritten(self.len());
        b.copy_from_slice(self);
        b
    }
}

impl Drop for Buf {
    fn drop(&mut self) {
        let v = std::mem::take(&mut self.0);
        if v.capacity() == 0 {
            return;
        }
        // During thread exit the pool may already be gone: the buffer is then freed.
        let _ = POOL.try_with(|pool| {
            let mut pool = pool.borrow_mut();
            if pool.len() < POOL_BUFFERS {
                pool.push(v);
            }
        });
    }
}

impl Deref for Buf {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.0
    }
}

impl<'a> IntoIterator for &'a Buf {
    type Item = &'a f32;
    type IntoIter = std::slice::Iter<'a, f32>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

impl DerefMut for Buf {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.0
    }
}

/// Fills this thread's pool with as many buffers as it keeps, each `len` copies of
/// `value` (a test's poison: a buffer read before it is written then shows).
#[cfg(test)]
pub(crate) fn fill_pool_for_tests(value: f32, len: usize) {
    let buffers: Vec<Buf> = (0..POOL_BUFFERS).map(|_| Buf(vec![value; len])).collect();
    drop(buffers);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_buffer_is_handed_out_again_and_zeroed_only_when_asked() {
        let mut a = Buf::overwritten(100);
        a.fill(7.0);
        let ptr = a.as_ptr();
        drop(a);
        let b = Buf::overwritten(90);
        assert_eq!(b.as_ptr(), ptr, "the pooled buffer is reused");
        assert_eq!(b.len(), 90);
        assert!(b.iter().all(|&v| v == 7.0), "overwritten() does not clear");
        drop(b);
        let c = Buf::zeroed(100);
        assert_eq!(c.as_ptr(), ptr);
        assert!(c.iter().all(|&v| v.to_bits() == 0));
    }

    #[test]
    fn a_larger_request_than_any_pooled_buffer_gets_a_new_one() {
        let small = Buf::overwritten(10);
        let ptr = small.as_ptr();
        drop(small);
        let big = Buf::zeroed(10_000);
        assert_ne!(big.as_ptr(), ptr);
        assert_eq!(big.len(), 10_000);
        assert!(big.iter().all(|&v| v == 0.0));
    }
}
