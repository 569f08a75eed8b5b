//! The leaf kernels written in AVX2 intrinsics. The compiler's own vectorisation of
//! [`super::add_terms`] for AVX2 (two 8-lane halves of a 16-slot block) interleaves the
//! halves with shuffles and permutes, more instructions than the arithmetic itself
//! (seen in `perf annotate` on an AMD EPYC without AVX-512). These are the same
//! operations, slot by slot and term by term in dimension order (a subtraction, a
//! product and a sum, each rounded, no fused multiply-add), so every distance has the
//! bits of [`super::leaf_one`] and [`super::leaf_group`], hence of the scan.

use super::{improve, partial_dims, LEAF};
use std::arch::x86_64::*;

const _: () = assert!(LEAF == 16, "two 8-lane halves per block");

/// Whether the CPU has AVX2 (cached by the standard library).
#[inline(always)]
pub fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx2")
}

/// Adds coordinates `from..to`' squared differences between the block at `p` and
/// `q` to the halves `a`.
///
/// # Safety
/// AVX2; `p` points at a block of at least `to` coordinates of `LEAF` slots;
/// `q.len() >= to`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn terms(p: *const f32, q: &[f32], from: usize, to: usize, a: &mut [__m256; 2]) {
    debug_assert!(q.len() >= to);
    // An index loop: an iterator's `next` is not inlined into a function of
    // another target feature.
    let mut i = from;
    while i < to {
        let qv = _mm256_set1_ps(*q.get_unchecked(i));
        let t0 = _mm256_sub_ps(_mm256_loadu_ps(p.add(i * LEAF)), qv);
        let t1 = _mm256_sub_ps(_mm256_loadu_ps(p.add(i * LEAF + 8)), qv);
        a[0] = _mm256_add_ps(a[0], _mm256_mul_ps(t0, t0));
        a[1] = _mm256_add_ps(a[1], _mm256_mul_ps(t1, t1));
        i += 1;
    }
}

/// Whether some slot of `a` is strictly below `lim`.
#[inline]
#[target_feature(enable = "avx2")]
fn any_below(a: &[__m256; 2], lim: f32) -> bool {
    let l = _mm256_set1_ps(lim);
    let below = _mm256_or_ps(
        _mm256_cmp_ps::<_CMP_LT_OQ>(a[0], l),
        _mm256_cmp_ps::<_CMP_LT_OQ>(a[1], l),
    );
    _mm256_movemask_ps(below) != 0
}

/// Stores the halves as the slots' sums.
#[inline]
#[target_feature(enable = "avx2")]
fn slots(a: &[__m256; 2]) -> [f32; LEAF] {
    let mut out = [0f32; LEAF];
    let (lo, hi) = out.split_at_mut(8);
    // SAFETY: each half of `out` holds 8 floats.
    unsafe {
        _mm256_storeu_ps(lo.as_mut_ptr(), a[0]);
        _mm256_storeu_ps(hi.as_mut_ptr(), a[1]);
    }
    out
}

/// [`super::leaf_one`] in intrinsics.
///
/// # Safety
/// AVX2; `blk` is a whole block (`q.len() * LEAF` values), `ids` its `LEAF` rows.
#[target_feature(enable = "avx2")]
pub unsafe fn leaf_one(blk: &[f32], ids: &[u32], q: &[f32], best: &mut (f32, usize)) {
    let d = q.len();
    assert!(blk.len() >= d * LEAF && ids.len() == LEAF);
    let p = blk.as_ptr();
    let mut a = [_mm256_setzero_ps(); 2];
    let h = partial_dims(d);
    terms(p, q, 0, h, &mut a);
    if !any_below(&a, best.0) {
        return;
    }
    terms(p, q, h, d, &mut a);
    if any_below(&a, best.0) {
        improve(&slots(&a), ids, best);
    }
}

/// [`super::leaf_range`] in intrinsics.
///
/// # Safety
/// AVX2; `blk` is a whole block (`q.len() * LEAF` values), `ids` its `LEAF` rows.
#[target_feature(enable = "avx2")]
pub unsafe fn leaf_range(blk: &[f32], ids: &[u32], q: &[f32], r2: f32, out: &mut Vec<(f32, u32)>) {
    let d = q.len();
    assert!(blk.len() >= d * LEAF && ids.len() == LEAF);
    let p = blk.as_ptr();
    let mut a = [_mm256_setzero_ps(); 2];
    // At most `r2` is below the next float up (`+inf` for the largest: unused
    // slots stay out).
    let lim = r2.next_up();
    let h = partial_dims(d);
    terms(p, q, 0, h, &mut a);
    if !any_below(&a, lim) {
        return;
    }
    terms(p, q, h, d, &mut a);
    if any_below(&a, lim) {
        for (&x, &id) in slots(&a).iter().zip(ids) {
            if x <= r2 {
                out.push((x, id));
            }
        }
    }
}

/// [`super::leaf_group`] in intrinsics.
///
/// # Safety
/// AVX2; `blk` is a whole block (`d * LEAF` values), `ids` its `LEAF` rows, `qs`
/// holds the group's rows of `d` coordinates, `o <= d`.
#[target_feature(enable = "avx2")]
pub unsafe fn leaf_group(
    blk: &[f32],
    ids: &[u32],
    d: usize,
    o: usize,
    qs: &[f32],
    best: &mut [(f32, usize)],
    active: u64,
) {
    assert!(blk.len() >= d * LEAF && ids.len() == LEAF && o <= d);
    let p = blk.as_ptr();
    let mut shared = [_mm256_setzero_ps(); 2];
    terms(p, &qs[..d], 0, o, &mut shared);
    let mut m = active;
    while m != 0 {
        let c = m.trailing_zeros() as usize;
        m &= m - 1;
        // Adding non-negative terms never lowers an `f32` sum.
        if !any_below(&shared, best[c].0) {
            continue;
        }
        let mut a = shared;
        terms(p, &qs[c * d..(c + 1) * d], o, d, &mut a);
        if any_below(&a, best[c].0) {
            improve(&slots(&a), ids, &mut best[c]);
        }
    }
}
