//! Per-thread pools of large matrix buffers, one per scalar type.

use std::cell::RefCell;
use std::collections::HashMap;

/// Buffers at least this long (32 KiB of f64, 16 KiB of f32) are recycled.
pub(crate) const POOL_MIN_LEN: usize = 1 << 12;
/// Each pool keeps at most this many bytes per thread: enough for every buffer of one training
/// step's tapes at 700 points (≈ 430 MiB on one thread), so a steady training loop reuses them
/// all. (1 GiB raised the peak at 7 000 points from 0.73 to 1.0 GB; 512 MiB: 0.77 GB.)
const POOL_MAX_BYTES: usize = 512 << 20;

/// Per-thread free lists of large buffers, by capacity. A training loop builds a fresh tape
/// every step; without recycling, the allocator returned those megabytes to the OS and every
/// step page-faulted all of them back in (measured ~13 000 page faults per forward + backward
/// at width 64, batch 1000). Each step asks for the same sizes as the last, so a request takes
/// a buffer of exactly its length when there is one (a first fit within 2× left ~50 requests
/// per step unserved), else the smallest one up to twice its length.
pub struct BufferPool<T> {
    free: HashMap<usize, Vec<Vec<T>>>,
    bytes: usize,
}

impl<T> Default for BufferPool<T> {
    fn default() -> Self {
        Self {
            free: HashMap::new(),
            bytes: 0,
        }
    }
}

/// A scalar type with a per-thread [`BufferPool`] of its own (private to the crate, which
/// seals [`Real`](crate::Real)).
pub trait Pooled: Sized + Copy + Default + 'static {
    /// Runs `f` on this thread's pool (`None` while the thread is being torn down).
    fn with_pool<R>(f: impl FnOnce(&mut BufferPool<Self>) -> R) -> Option<R>;
}

thread_local! {
    static POOL_F64: RefCell<BufferPool<f64>> = RefCell::new(BufferPool::default());
    static POOL_F32: RefCell<BufferPool<f32>> = RefCell::new(BufferPool::default());
}

impl Pooled for f64 {
    fn with_pool<R>(f: impl FnOnce(&mut BufferPool<Self>) -> R) -> Option<R> {
        POOL_F64.try_with(|p| f(&mut p.borrow_mut())).ok()
    }
}

impl Pooled for f32 {
    fn with_pool<R>(f: impl FnOnce(&mut BufferPool<Self>) -> R) -> Option<R> {
        POOL_F32.try_with(|p| f(&mut p.borrow_mut())).ok()
    }
}

/// A buffer of `len` whose contents are unspecified: a recycled one when large (holding the
/// values of its last use), else fresh zeros. Callers overwrite every entry.
pub(crate) fn pooled_buffer<T: Pooled>(len: usize) -> Vec<T> {
    if len >= POOL_MIN_LEN {
        let reused = T::with_pool(|p| {
            let cap = if p.free.get(&len).is_some_and(|v| !v.is_empty()) {
                len
            } else {
                // No exact match: the smallest pooled capacity up to 2 × len.
                p.free
                    .iter()
                    .filter(|(c, v)| **c > len && **c <= 2 * len && !v.is_empty())
                    .map(|(c, _)| *c)
                    .min()?
            };
            let b = p.free.get_mut(&cap)?.pop()?;
            p.bytes -= b.capacity() * size_of::<T>();
            Some(b)
        })
        .flatten();
        if let Some(mut b) = reused {
            // Within capacity: shrinking keeps the old values, growing fills with zeros.
            b.resize(len, T::default());
            return b;
        }
    }
    vec![T::default(); len]
}

/// A zeroed buffer of `len`, recycled when large.
pub(crate) fn zeroed_buffer<T: Pooled>(len: usize) -> Vec<T> {
    let mut b = pooled_buffer(len);
    if len >= POOL_MIN_LEN {
        b.fill(T::default());
    }
    b
}

/// Returns a large buffer to this thread's pool of its type (while the pool has room).
pub(crate) fn recycle<T: Pooled>(buf: Vec<T>) {
    let bytes = buf.capacity() * size_of::<T>();
    if buf.capacity() >= POOL_MIN_LEN {
        let _ = T::with_pool(|p| {
            if p.bytes + bytes <= POOL_MAX_BYTES {
                p.bytes += bytes;
                p.free.entry(buf.capacity()).or_default().push(buf);
            }
        });
    }
}
