//! Spreading a request's work over all cores: the one map over items (rotations, problems,
//! matrices, frames) and the chunked fill that the distance kernels write into.
//!
//! Below [`PARALLEL_THRESHOLD`] everything runs on the calling thread: a request that small
//! finishes in well under a millisecond, and fanning out would cost more than it saves.

use rayon::prelude::*;

/// Items (or items plus the points they carry) from which work is spread over all cores.
pub const PARALLEL_THRESHOLD: usize = 16 * 1024;

/// Outputs per task of [`fill_chunked`]: large enough to amortise a task, small enough to stay in
/// cache and to balance two cores.
pub const KERNEL_CHUNK: usize = 8 * 1024;

/// `f(index, item)` over a slice, in order; on all cores when `parallel`.
pub fn map_indexed<T: Sync, U: Send>(
    items: &[T],
    parallel: bool,
    f: impl Fn(usize, &T) -> U + Sync + Send,
) -> Vec<U> {
    if parallel && items.len() > 1 {
        items.par_iter().enumerate().map(|(i, x)| f(i, x)).collect()
    } else {
        items.iter().enumerate().map(|(i, x)| f(i, x)).collect()
    }
}

/// `f(item)` over a slice, in order, on all cores from [`PARALLEL_THRESHOLD`] items.
pub fn map_slice<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    map_indexed(items, items.len() >= PARALLEL_THRESHOLD, |_, x| f(x))
}

/// A vector of `n` values written by `fill(offset, chunk)` for consecutive chunks, on all cores
/// from [`PARALLEL_THRESHOLD`] values (one call over everything below it).
pub fn fill_chunked<T: Copy + Default + Send>(
    n: usize,
    fill: impl Fn(usize, &mut [T]) + Sync + Send,
) -> Vec<T> {
    let mut out = vec![T::default(); n];
    if n >= PARALLEL_THRESHOLD {
        out.par_chunks_mut(KERNEL_CHUNK)
            .enumerate()
            .for_each(|(c, chunk)| fill(c * KERNEL_CHUNK, chunk));
    } else {
        fill(0, &mut out);
    }
    out
}

/// `f(chunk of items, chunk of outputs)` over equal-length chunks of `items` and of a new vector
/// of `items.len()` values, as [`fill_chunked`] does it.
pub fn map_chunked<S: Sync, T: Copy + Default + Send>(
    items: &[S],
    f: impl Fn(&[S], &mut [T]) + Sync + Send,
) -> Vec<T> {
    fill_chunked(items.len(), |k0, out: &mut [T]| {
        if let Some(chunk) = items.get(k0..k0 + out.len()) {
            f(chunk, out);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_map_keeps_the_order_on_one_core_and_on_all() {
        for n in [0, 1, 7, PARALLEL_THRESHOLD + 3 * KERNEL_CHUNK + 11] {
            let items: Vec<usize> = (0..n).collect();
            let twice: Vec<usize> = items.iter().map(|i| 2 * i).collect();
            assert_eq!(map_slice(&items, |i| 2 * i), twice);
            assert_eq!(map_indexed(&items, true, |k, i| k + i), twice);
            assert_eq!(map_indexed(&items, false, |k, i| k + i), twice);
            assert_eq!(
                fill_chunked(n, |k0, out: &mut [usize]| {
                    for (k, o) in out.iter_mut().enumerate() {
                        *o = 2 * (k0 + k);
                    }
                }),
                twice
            );
            assert_eq!(
                map_chunked(&items, |c, out: &mut [usize]| {
                    for (o, i) in out.iter_mut().zip(c) {
                        *o = 2 * i;
                    }
                }),
                twice
            );
        }
    }
}
