//! Buffers of the CPU kernels, recycled through a process-wide pool.
//!
//! A training step needs the same large buffers again and again: activations saved for the
//! backward pass, the gradients between two layers, padded inputs. Fresh memory of that
//! size comes from the operating system a page at a time, each page zeroed on its first
//! touch (a page fault every 4 KiB), and the allocator hands it back once the step frees it:
//! at large batches that costs more than the arithmetic. A [`Buffer`] takes its memory from a
//! pool of earlier buffers of about its size and returns it there when dropped. The pool is
//! cut into shards, one for each thread of the rayon pool at hand (and one for the others),
//! so that threads taking and giving buffers at the same time seldom wait on one another.

use super::Float;
use rayon::prelude::*;
use std::ops::{Deref, DerefMut};
use std::sync::Mutex;

/// Buffers smaller than this many bytes bypass the pool: the allocator reuses small blocks
/// well by itself (and zeroing them costs little).
const MIN_POOLED_BYTES: usize = 4 << 10;

/// The most free buffers a shard of a pool keeps; beyond, the smallest is released.
const MAX_FREE: usize = 64;

/// The shards of a pool: the threads of a rayon pool share the first `SHARDS - 1` by their
/// index, all other threads the last.
const SHARDS: usize = 8;

/// Values from which [`Buffer::zeros`] shares the zeroing with the other threads.
const PARALLEL_ZEROS: usize = 1 << 18;

/// Free buffers of one element type, for reuse.
#[derive(Debug)]
pub struct Pool<E> {
    shards: [Mutex<Vec<Vec<E>>>; SHARDS],
}

impl<E: Float> Pool<E> {
    /// An empty pool.
    pub(crate) const fn new() -> Self {
        Pool {
            shards: [const { Mutex::new(Vec::new()) }; SHARDS],
        }
    }

    /// The free buffers of shard `shard`.
    fn free(&self, shard: usize) -> std::sync::MutexGuard<'_, Vec<Vec<E>>> {
        self.shards[shard].lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The shard of the calling thread.
    fn own_shard() -> usize {
        rayon::current_thread_index().map_or(SHARDS - 1, |i| i % (SHARDS - 1))
    }

    /// A vector of `len` values: the free one of the smallest capacity that holds them (and
    /// at most twice as many, so that a large buffer is not spent on a small need) with its
    /// old contents, from the calling thread's shard or else from the first other shard
    /// that has one; or a new one of zeros.
    fn take(&self, len: usize) -> Vec<E> {
        let pooled = len * std::mem::size_of::<E>() >= MIN_POOLED_BYTES;
        let own = Self::own_shard();
        let from = |shard: usize| {
            let mut free = self.free(shard);
            let best = (0..free.len())
                .filter(|&i| (len..=2 * len).contains(&free[i].capacity()))
                .min_by_key(|&i| free[i].capacity())?;
            Some(free.swap_remove(best))
        };
        let reused = pooled.then(|| {
            std::iter::once(own)
                .chain((0..SHARDS).filter(|&s| s != own))
                .find_map(from)
        });
        match reused.flatten() {
            Some(mut data) => {
                data.resize(len, E::zero());
                data
            }
            None => vec![E::zero(); len],
        }
    }

    /// Keeps `data` for reuse in the calling thread's shard (or releases it, when small or
    /// when the shard is full).
    fn give(&self, data: Vec<E>) {
        if data.capacity() * std::mem::size_of::<E>() < MIN_POOLED_BYTES {
            return;
        }
        let mut free = self.free(Self::own_shard());
        free.push(data);
        if free.len() > MAX_FREE {
            let smallest = (0..free.len())
                .min_by_key(|&i| free[i].capacity())
                .expect("the pool is not empty");
            free.swap_remove(smallest);
        }
    }
}

/// A slice of values whose memory comes from, and goes back to, the pool of its element
/// type (see the module documentation).
#[derive(Debug)]
pub struct Buffer<E: Float> {
    data: Vec<E>,
}

impl<E: Float> Buffer<E> {
    /// `len` values left from an earlier use of the memory: for a buffer that the caller
    /// overwrites before reading.
    pub(crate) fn reused(len: usize) -> Self {
        Buffer {
            data: E::pool().take(len),
        }
    }

    /// `len` zeros (written by the threads of the current rayon pool for a large buffer: a
    /// large kernel's gradient sums are megabytes, which one thread alone zeroes while the
    /// others wait).
    pub(crate) fn zeros(len: usize) -> Self {
        let mut buffer = Self::reused(len);
        if len >= PARALLEL_ZEROS {
            buffer
                .par_chunks_mut(PARALLEL_ZEROS / 2)
                .for_each(|run| run.fill(E::zero()));
        } else {
            buffer.fill(E::zero());
        }
        buffer
    }

    /// A copy of `values`.
    pub(crate) fn copy_of(values: &[E]) -> Self {
        let mut buffer = Self::reused(values.len());
        buffer.copy_from_slice(values);
        buffer
    }
}

impl<E: Float> Deref for Buffer<E> {
    type Target = [E];

    fn deref(&self) -> &[E] {
        &self.data
    }
}

impl<E: Float> DerefMut for Buffer<E> {
    fn deref_mut(&mut self) -> &mut [E] {
        &mut self.data
    }
}

impl<E: Float> Drop for Buffer<E> {
    fn drop(&mut self) {
        E::pool().give(std::mem::take(&mut self.data));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values per buffer above the pooling threshold.
    const LEN: usize = MIN_POOLED_BYTES / 8 + 1;

    #[test]
    fn a_dropped_buffer_is_reused_with_its_contents() {
        let pool = Pool::<f64>::new();
        let mut data = pool.take(LEN);
        data.fill(3.0);
        let address = data.as_ptr();
        pool.give(data);
        let again = pool.take(LEN - 1);
        assert_eq!(again.as_ptr(), address);
        assert!(again.iter().all(|&v| v == 3.0));
        // Growing within the capacity keeps the memory and zero-fills the new part.
        pool.give(again);
        let grown = pool.take(LEN);
        assert_eq!((grown.as_ptr(), grown[LEN - 1]), (address, 0.0));
    }

    #[test]
    fn buffers_far_larger_than_needed_or_small_are_not_reused() {
        let pool = Pool::<f64>::new();
        let big = pool.take(4 * LEN);
        let address = big.as_ptr();
        pool.give(big);
        let small_need = pool.take(LEN);
        assert_ne!(small_need.as_ptr(), address);
        pool.give(vec![1.0; 4]);
        assert_eq!(pool.free(Pool::<f64>::own_shard()).len(), 1);
    }

    #[test]
    fn a_buffer_given_on_one_thread_is_reused_on_another() {
        let pool = Pool::<f64>::new();
        let threads = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool");
        let address = threads.install(|| {
            let data = pool.take(LEN);
            let address = data.as_ptr() as usize;
            pool.give(data);
            address
        });
        // Kept in the shard of the worker that gave it, not in this thread's.
        assert!(pool.free(Pool::<f64>::own_shard()).is_empty());
        let again = pool.take(LEN);
        assert_eq!(again.as_ptr() as usize, address);
    }

    #[test]
    fn a_full_shard_releases_its_smallest_buffer() {
        let pool = Pool::<f64>::new();
        for i in 0..=MAX_FREE {
            pool.give(vec![0.0; LEN + i]);
        }
        let free = pool.free(Pool::<f64>::own_shard());
        assert_eq!(free.len(), MAX_FREE);
        assert!(free.iter().all(|v| v.capacity() > LEN));
    }

    #[test]
    fn zeros_are_zeros_after_any_earlier_use() {
        // Small buffers, and large ones zeroed by the threads (one value past whole runs).
        let threads = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a thread pool");
        for len in [2 * LEN, 3 * PARALLEL_ZEROS / 2 + 1] {
            threads.install(|| {
                drop(Buffer::<f32>::copy_of(&vec![5.0; len]));
                let zeros = Buffer::<f32>::zeros(len);
                assert_eq!(zeros.len(), len);
                assert!(zeros.iter().all(|&v| v == 0.0), "{len} values");
            });
        }
    }
}
