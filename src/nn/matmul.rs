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

/// `C = (accumulate ? C : 0) + op(A) * op(B)` for densely packed row-major matrices:
/// `C` is `m x n`; `op(A)` is `m x k` (stored `m x k` for [`Op::N`], `k x m` for
/// [`Op::T`]); `op(B)` is `k x n` (stored `k x n` or `n x k`).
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
    let (a_rs, a_cs) = match op_a {
        Op::N => (k as isize, 1isize),
        Op::T => (1isize, m as isize),
    };
    let (b_rs, b_cs) = match op_b {
        Op::N => (n as isize, 1isize),
        Op::T => (1isize, k as isize),
    };
    // SAFETY: the asserts above guarantee every index the kernel touches
    // (row < m, col < n, depth < k with the strides chosen) lies inside the slices,
    // and `c` does not alias `a` or `b` (distinct borrows).
    unsafe {
        gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.as_ptr(),
            a_cs,
            a_rs,
            b.as_ptr(),
            b_cs,
            b_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            super::parallel::gemm_parallelism(),
        );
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
}
