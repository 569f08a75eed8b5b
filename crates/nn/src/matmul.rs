//! A safe row-major wrapper over `gemm::gemm` (`f32`), on [`super::parallel`]'s threads.

use gemm::gemm;

/// Whether an operand is used as stored or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// Use the stored row-major matrix as is.
    N,
    /// Use the transpose of the stored row-major matrix.
    T,
}

/// Products of at least this many multiply-adds are computed as two halves of `C`
/// (each half its own gemm call), side by side when [`super::parallel::threads`] > 1.
/// Below it the split would cost more than a second thread saves.
pub const SPLIT_MIN_WORK: usize = 1 << 21;

/// How a product is cut: by the shape alone, never by the thread count, so every
/// thread count makes the same gemm calls and gets the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// One call.
    Whole,
    /// Rows `..m/2` and `m/2..` of `C`.
    Rows,
    /// Columns `..n/2` and `n/2..` of `C`.
    Cols,
}

/// The cut of an `m x n x k` product: halves along the longer side of `C`, once the
/// work reaches [`SPLIT_MIN_WORK`] and that side has at least 32 rows or columns.
pub fn split_of(m: usize, n: usize, k: usize) -> Split {
    if m.saturating_mul(n).saturating_mul(k) < SPLIT_MIN_WORK || m.max(n) < 32 {
        Split::Whole
    } else if n >= m {
        Split::Cols
    } else {
        Split::Rows
    }
}

/// A raw pointer that may cross to a worker thread: the two halves of a product write
/// disjoint parts of `C` and only read `A` and `B`.
#[derive(Clone, Copy)]
struct Shared<T>(*mut T);
// SAFETY: used only by `matmul`, whose two halves touch disjoint elements of `C` and
// read `A` and `B`; the borrows they come from outlive both halves (rayon::join).
unsafe impl<T> Send for Shared<T> {}
unsafe impl<T> Sync for Shared<T> {}

/// One gemm call on a block of the product: `C[r0.., c0..]` (`mm x nn`) from rows
/// `r0..` of `op(A)` and columns `c0..` of `op(B)`; strides as in [`matmul`].
///
/// # Safety
/// The block must lie inside the slices the strides were taken from, and no other
/// thread may touch the same elements of `C` at the same time.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_block(
    (mm, nn, k): (usize, usize, usize),
    c: Shared<f32>,
    c_rs: isize,
    accumulate: bool,
    a: Shared<f32>,
    (a_rs, a_cs): (isize, isize),
    b: Shared<f32>,
    (b_rs, b_cs): (isize, isize),
    (r0, c0): (usize, usize),
) {
    gemm(
        mm,
        nn,
        k,
        c.0.offset(r0 as isize * c_rs + c0 as isize),
        1,
        c_rs,
        accumulate,
        a.0.offset(r0 as isize * a_rs),
        a_cs,
        a_rs,
        b.0.offset(c0 as isize * b_cs),
        b_cs,
        b_rs,
        1.0,
        1.0,
        false,
        false,
        false,
        gemm::Parallelism::None,
    );
}

/// `C = (accumulate ? C : 0) + op(A) * op(B)` for densely packed row-major matrices:
/// `C` is `m x n`; `op(A)` is `m x k` (stored `m x k` for [`Op::N`], `k x m` for
/// [`Op::T`]); `op(B)` is `k x n` (stored `k x n` or `n x k`).
///
/// Large products are cut in two halves of `C` by [`split_of`] (the shape only) and
/// the halves run on two threads when the run has them. The cut does not depend on
/// the thread count, so every count makes the same gemm calls and gets the same bits.
///
/// Panics if a slice is too short or a dimension is zero.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    m: usize,
    n: usize,
    k: usize,
    c: &mut [f32],
    accumulate: bool,
    a: &[f32],
    op_a: Op,
    b: &[f32],
    op_b: Op,
) {
    assert!(m > 0 && n > 0 && k > 0, "matmul with an empty dimension");
    assert!(c.len() >= m * n, "matmul: C too short");
    assert!(a.len() >= m * k, "matmul: A too short");
    assert!(b.len() >= k * n, "matmul: B too short");
    let a_st = match op_a {
        Op::N => (k as isize, 1isize),
        Op::T => (1isize, m as isize),
    };
    let b_st = match op_b {
        Op::N => (n as isize, 1isize),
        Op::T => (1isize, k as isize),
    };
    let cp = Shared(c.as_mut_ptr());
    // Kept as `*mut` in the Send wrapper; gemm only reads A and B.
    let ap = Shared(a.as_ptr().cast_mut());
    let bp = Shared(b.as_ptr().cast_mut());
    let c_rs = n as isize;
    // The halves: (rows, cols, first row, first column) of each block.
    let blocks = match split_of(m, n, k) {
        Split::Whole => [(m, n, 0, 0), (0, 0, 0, 0)],
        Split::Rows => [(m / 2, n, 0, 0), (m - m / 2, n, m / 2, 0)],
        Split::Cols => [(m, n / 2, 0, 0), (m, n - n / 2, 0, n / 2)],
    };
    let run = move |(mm, nn, r0, c0): (usize, usize, usize, usize)| {
        if mm > 0 && nn > 0 {
            // SAFETY: the asserts above guarantee every index of the block (row < m,
            // col < n, depth < k with the strides chosen) lies inside the slices; the
            // two blocks write disjoint rows or columns of `c`, which does not alias
            // `a` or `b` (distinct borrows held for the whole call).
            unsafe {
                gemm_block(
                    (mm, nn, k),
                    cp,
                    c_rs,
                    accumulate,
                    ap,
                    a_st,
                    bp,
                    b_st,
                    (r0, c0),
                )
            }
        }
    };
    if blocks[1].0 > 0 && super::parallel::threads() > 1 {
        rayon::join(|| run(blocks[0]), || run(blocks[1]));
    } else {
        run(blocks[0]);
        run(blocks[1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(m: usize, n: usize, k: usize, a: &[f32], ta: bool, b: &[f32], tb: bool) -> Vec<f64> {
        let mut c = vec![0.0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                let mut s = 0.0f64;
                for d in 0..k {
                    let x = if ta { a[d * m + i] } else { a[i * k + d] };
                    let y = if tb { b[j * k + d] } else { b[d * n + j] };
                    s += f64::from(x) * f64::from(y);
                }
                c[i * n + j] = s;
            }
        }
        c
    }

    #[test]
    fn all_transpose_combinations_match_naive() {
        let (m, n, k) = (7, 5, 9);
        let a: Vec<f32> = (0..m * k).map(|i| ((i * 37 % 11) as f32) - 5.0).collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 13 % 7) as f32) * 0.5 - 1.0)
            .collect();
        for (oa, ta) in [(Op::N, false), (Op::T, true)] {
            for (ob, tb) in [(Op::N, false), (Op::T, true)] {
                let want = naive(m, n, k, &a, ta, &b, tb);
                let mut c = vec![1.0f32; m * n];
                matmul(m, n, k, &mut c, false, &a, oa, &b, ob);
                for (x, y) in c.iter().zip(&want) {
                    assert!((f64::from(*x) - y).abs() < 1e-4, "{oa:?}{ob:?}");
                }
                let mut c = vec![1.0f32; m * n];
                matmul(m, n, k, &mut c, true, &a, oa, &b, ob);
                for (x, y) in c.iter().zip(&want) {
                    assert!((f64::from(*x) - (y + 1.0)).abs() < 1e-4, "acc {oa:?}{ob:?}");
                }
            }
        }
    }

    #[test]
    fn split_products_match_naive_and_are_bit_identical_on_two_threads() {
        // Shapes that cut by rows, by columns, and one too small to cut.
        for (m, n, k) in [(96, 40, 700), (40, 96, 700), (33, 64, 1024), (8, 8, 8)] {
            let a: Vec<f32> = (0..m * k)
                .map(|i| ((i * 37 % 101) as f32) * 0.01 - 0.5)
                .collect();
            let b: Vec<f32> = (0..k * n)
                .map(|i| ((i * 13 % 89) as f32) * 0.02 - 0.9)
                .collect();
            let split = split_of(m, n, k);
            if (m, n) == (8, 8) {
                assert_eq!(split, Split::Whole);
            } else {
                assert_ne!(split, Split::Whole, "{m}x{n}x{k}");
            }
            for (oa, ta) in [(Op::N, false), (Op::T, true)] {
                for (ob, tb) in [(Op::N, false), (Op::T, true)] {
                    let want = naive(m, n, k, &a, ta, &b, tb);
                    let mut outs = Vec::new();
                    for threads in [1, 2] {
                        crate::parallel::set_threads(threads);
                        let mut c = vec![0.25f32; m * n];
                        matmul(m, n, k, &mut c, true, &a, oa, &b, ob);
                        outs.push(c);
                    }
                    crate::parallel::set_threads(1);
                    for (x, y) in outs[0].iter().zip(&want) {
                        let tol = 1e-4 * (1.0 + y.abs());
                        assert!(
                            (f64::from(*x) - (y + 0.25)).abs() < tol,
                            "{m}x{n}x{k} {oa:?}{ob:?}"
                        );
                    }
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&outs[0]), bits(&outs[1]), "{m}x{n}x{k} {oa:?}{ob:?}");
                }
            }
        }
    }
}
