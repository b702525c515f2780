//! `out = inp · W` for one to three rows: the tape-free path's product when one query (and its
//! tangents) goes through a layer.
//!
//! A general GEMM spends most of a 3 × 64 · 64 × 64 product deciding how to split and pack it
//! (faer's matrix–vector and small-m kernels were half of a single query's time). Here the
//! weights are stored once per parameter update as column panels ([`pack_panels`]), and each
//! panel is streamed once into register tiles of [`COL_BLOCK`] output columns per row with
//! fused multiply-adds. A layer too large for one core's cache (ResNet 10 × 512: 2 MiB per
//! weight matrix) is split by columns over rayon's threads; every output entry is computed the
//! same way whichever thread runs it, so results do not depend on the thread count.

use crate::fma::mul_add;
use crate::real::Real;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// Output columns per register tile (two AVX-512 or four AVX2 registers per row).
const COL_BLOCK: usize = 16;

/// Most rows for which [`matmul_few_rows`] is used instead of faer's GEMM: one query with up
/// to two tangents. Measured on the development machine (MLP 3 × 64 and ResNet 10 × 512, one
/// query): one row 134 → 114 µs per `Tangent` query (faer's matrix–vector path), three rows at
/// width 512 39 → 31 ms per `BackwardJacobian` query, three rows at width 64 within 5 % of faer.
pub(crate) const FEW_ROWS: usize = 3;

/// Multiply-adds per row above which a column range is split in two for rayon: a 512 × 512
/// layer is split once, a 64 × 64 layer (4 096) never (a thread hand-off costs more than it).
const PARALLEL_MIN: usize = 1 << 17;

/// Rearranges a k × n row-major weight matrix into column panels for [`matmul_few_rows`]:
/// panel j (columns `16j..16j + c`) sits at offset 16 j k and holds the k × c block row-major
/// when c = [`COL_BLOCK`] (a tile streams its weights contiguously), or transposed, c × k,
/// for a last panel narrower than a tile (each of its outputs is one contiguous dot product).
///
/// # Panics
/// If `w` or `panels` is shorter than k × n.
pub(crate) fn pack_panels(w: &[f64], k: usize, n: usize, panels: &mut [f64]) {
    for j0 in (0..n).step_by(COL_BLOCK) {
        let c = (n - j0).min(COL_BLOCK);
        let panel = &mut panels[k * j0..k * (j0 + c)];
        if c == COL_BLOCK {
            for (kk, row) in panel.chunks_exact_mut(c).enumerate() {
                row.copy_from_slice(&w[kk * n + j0..kk * n + j0 + c]);
            }
        } else {
            for (j, col) in panel.chunks_exact_mut(k).enumerate() {
                for (kk, x) in col.iter_mut().enumerate() {
                    *x = w[kk * n + j0 + j];
                }
            }
        }
    }
}

/// Whether [`matmul_few_rows`] splits a k × n product over threads.
pub(crate) fn splits(k: usize, n: usize) -> bool {
    k * n > PARALLEL_MIN && n > COL_BLOCK
}

/// Runs `f` on one of rayon's worker threads (directly when already on one), so that the
/// layer splits of [`Network::splits_layers`](crate::Network::splits_layers) inside it are
/// cheap local joins, and keeps a second worker polling for those joins' halves until `f`
/// returns. Rayon puts an idle worker to sleep after a few rounds, and each wake-up costs more
/// than half a 512 × 512 layer; the polling worker executes any pending rayon work, so it
/// steals nothing from a busy pool. Nested calls on the same thread reuse the outer helper.
///
/// Measured (ResNet 10 × 512, one `BackwardJacobian` query, two threads, same run): rayon's
/// plain join 34–37 ms, with the polling helper 20–21 ms; the kernel's scheduler, a quarter of
/// both threads' time before, drops out of the profile.
///
/// ```
/// let sum = neural_field::on_worker(|| (1..=4).sum::<i32>());
/// assert_eq!(sum, 10);
/// ```
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let on_pool = rayon::current_thread_index().is_some();
    if on_pool && (rayon::current_num_threads() < 2 || HELPED.get()) {
        return f();
    }
    if rayon::current_num_threads() < 2 {
        return rayon::scope(|_| f());
    }
    let done = AtomicBool::new(false);
    rayon::scope(|s| {
        let owner = rayon::current_thread_index();
        let done = &done;
        s.spawn(move |_| {
            // Run by the owner itself (no other worker took it): nothing to help with.
            if rayon::current_thread_index() == owner {
                return;
            }
            while !done.load(Ordering::Acquire) {
                if rayon::yield_now() != Some(rayon::Yield::Executed) {
                    std::hint::spin_loop();
                }
            }
        });
        let _release = Helped::begin(done);
        f()
    })
}

/// Marks this thread as helped while alive; on drop (also when `f` panics, so the scope can
/// end) releases the helper and restores the outer state.
struct Helped<'a> {
    done: &'a AtomicBool,
    outer: bool,
}

impl<'a> Helped<'a> {
    fn begin(done: &'a AtomicBool) -> Self {
        let outer = HELPED.replace(true);
        Helped { done, outer }
    }
}

impl Drop for Helped<'_> {
    fn drop(&mut self) {
        HELPED.set(self.outer);
        self.done.store(true, Ordering::Release);
    }
}

thread_local! {
    /// Whether an [`on_worker`] helper is polling for this thread's joins.
    static HELPED: Cell<bool> = const { Cell::new(false) };
}

/// `out ← inp · W` with `inp` m × k and `out` m × n row-major (m ≤ [`FEW_ROWS`]), and W
/// (k × n) given as the panels of [`pack_panels`]. Each output entry is the sum over k in
/// order, with fused multiply-adds where the CPU has them.
///
/// # Panics
/// If m > [`FEW_ROWS`] or a slice is shorter than its shape.
pub(crate) fn matmul_few_rows(
    inp: &[f64],
    m: usize,
    k: usize,
    panels: &[f64],
    n: usize,
    out: &mut [f64],
) {
    assert!(
        m <= FEW_ROWS && inp.len() >= m * k && panels.len() >= k * n && out.len() >= m * n,
        "matmul_few_rows: shapes"
    );
    let (a, out) = (&inp[..m * k], &mut out[..m * n]);
    match m {
        3 => columns::<3>(a, k, panels, rows_of(out, n)),
        2 => columns::<2>(a, k, panels, rows_of(out, n)),
        1 => columns::<1>(a, k, panels, rows_of(out, n)),
        _ => {}
    }
}

/// The `R` rows of an R × n buffer as separate slices.
fn rows_of<const R: usize>(out: &mut [f64], n: usize) -> [&mut [f64]; R] {
    let mut rows = out.chunks_exact_mut(n);
    std::array::from_fn(|_| rows.next().expect("R rows of n"))
}

/// The output columns held by `outs` (each row's slice of the same column range, starting at
/// a panel boundary) from the panels that start there.
fn columns<const R: usize>(a: &[f64], k: usize, panels: &[f64], outs: [&mut [f64]; R]) {
    let width = outs[0].len();
    if splits(k, width) {
        let split = width / COL_BLOCK / 2 * COL_BLOCK;
        let mut left: [&mut [f64]; R] = std::array::from_fn(|_| Default::default());
        let mut right: [&mut [f64]; R] = std::array::from_fn(|_| Default::default());
        for ((row, l), r) in outs.into_iter().zip(&mut left).zip(&mut right) {
            (*l, *r) = row.split_at_mut(split);
        }
        let (pl, pr) = panels.split_at(k * split);
        rayon::join(
            || columns::<R>(a, k, pl, left),
            || columns::<R>(a, k, pr, right),
        );
        return;
    }
    let mut outs = outs;
    for j0 in (0..width).step_by(COL_BLOCK) {
        let c = (width - j0).min(COL_BLOCK);
        let panel = &panels[k * j0..k * (j0 + c)];
        if c == COL_BLOCK {
            tile::<R>(a, k, panel, &mut outs, j0);
        } else {
            narrow_tile::<R>(a, k, panel, c, &mut outs, j0);
        }
    }
}

/// Columns `j0..j0 + 16` of the `R` output rows, accumulated in registers over one full panel.
#[inline(always)]
fn tile<const R: usize>(a: &[f64], k: usize, panel: &[f64], outs: &mut [&mut [f64]; R], j0: usize) {
    let mut acc = [[0.0; COL_BLOCK]; R];
    let rows: [&[f64]; R] = std::array::from_fn(|r| &a[r * k..(r + 1) * k]);
    for (kk, wr) in panel.chunks_exact(COL_BLOCK).enumerate() {
        for (accr, row) in acc.iter_mut().zip(&rows) {
            let x = row[kk];
            for (s, wj) in accr.iter_mut().zip(wr) {
                *s = mul_add(x, *wj, *s);
            }
        }
    }
    for (o, accr) in outs.iter_mut().zip(&acc) {
        o[j0..j0 + COL_BLOCK].copy_from_slice(accr);
    }
}

/// A panel narrower than a full tile (the last `c` < 16 columns, stored transposed): one dot
/// product per output entry.
fn narrow_tile<const R: usize>(
    a: &[f64],
    k: usize,
    panel: &[f64],
    c: usize,
    outs: &mut [&mut [f64]; R],
    j0: usize,
) {
    for (r, o) in outs.iter_mut().enumerate() {
        let x = &a[r * k..(r + 1) * k];
        for (j, col) in panel.chunks_exact(k).take(c).enumerate() {
            o[j0 + j] = dot(x, col);
        }
    }
}

/// Lanes of [`dot`]'s partial sums (one AVX-512 or two AVX2 registers).
const DOT_LANES: usize = 8;

/// Σ xᵢ yᵢ over [`DOT_LANES`] interleaved partial sums, added pairwise at the end: a fixed
/// order, so the result does not depend on where the slices sit in memory.
pub(crate) fn dot<T: Real>(x: &[T], y: &[T]) -> T {
    let mut acc = [T::ZERO; DOT_LANES];
    let (xc, yc) = (x.chunks_exact(DOT_LANES), y.chunks_exact(DOT_LANES));
    let tail: T = xc
        .remainder()
        .iter()
        .zip(yc.remainder())
        .fold(T::ZERO, |s, (a, b)| mul_add(*a, *b, s));
    for (xs, ys) in xc.zip(yc) {
        for ((s, a), b) in acc.iter_mut().zip(xs).zip(ys) {
            *s = mul_add(*a, *b, *s);
        }
    }
    let mut width = DOT_LANES;
    while width > 1 {
        width /= 2;
        for l in 0..width {
            let upper = acc[l + width];
            acc[l] += upper;
        }
    }
    acc[0] + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row count up to [`FEW_ROWS`], column counts around the tile width and layers large
    /// enough to be split over threads agree with a plain triple loop to rounding.
    #[test]
    fn matches_the_triple_loop() {
        let value = |i: usize| ((i as f64) * 0.618_033_988_75).sin();
        for (k, n) in [
            (3, 64),
            (64, 64),
            (64, 2),
            (5, 17),
            (1, 1),
            (33, 40),
            (512, 512),
            (300, 600),
        ] {
            let w: Vec<f64> = (0..k * n).map(|i| value(i + 7)).collect();
            for m in 1..=FEW_ROWS {
                let inp: Vec<f64> = (0..m * k).map(value).collect();
                let mut panels = vec![f64::NAN; k * n];
                pack_panels(&w, k, n, &mut panels);
                let mut out = vec![f64::NAN; m * n];
                matmul_few_rows(&inp, m, k, &panels, n, &mut out);
                for r in 0..m {
                    for j in 0..n {
                        let want: f64 = (0..k).map(|kk| inp[r * k + kk] * w[kk * n + j]).sum();
                        let got = out[r * n + j];
                        assert!(
                            (got - want).abs() <= 1e-13 * (1.0 + want.abs()),
                            "m {m}, k {k}, n {n}, ({r}, {j}): {got} vs {want}"
                        );
                    }
                }
            }
        }
    }

    /// A layer split over threads gives the same bits on one thread as on two.
    #[test]
    fn split_layers_do_not_depend_on_the_thread_count() {
        let (k, n) = (512, 512);
        assert!(splits(k, n) && !splits(64, 64));
        let value = |i: usize| ((i as f64) * 0.414_213_562_37).cos();
        let w: Vec<f64> = (0..k * n).map(value).collect();
        let mut panels = vec![0.0; k * n];
        pack_panels(&w, k, n, &mut panels);
        let inp: Vec<f64> = (0..3 * k).map(|i| value(i + 3)).collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![0.0; 3 * n];
            pool.install(|| matmul_few_rows(&inp, 3, k, &panels, n, &mut out));
            out.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn on_worker_nests_and_ends_when_its_closure_panics() {
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let nested = pool.install(|| on_worker(|| on_worker(|| 6 * 7)));
            assert_eq!(nested, 42);
            let caught = pool
                .install(|| std::panic::catch_unwind(|| on_worker(|| panic!("inside on_worker"))));
            assert!(caught.is_err());
            // The helper was released: later calls on the same pool still run.
            assert_eq!(pool.install(|| on_worker(|| 1)), 1);
            assert!(!pool.install(|| HELPED.get()));
        }
    }
}
