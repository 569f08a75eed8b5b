//! The sketch's block check in AVX2 intrinsics: two grid coordinates per `vpmaddwd`,
//! the same exact integer sums as [`super::block_min_plain`].

use super::{Block, PAIRS};
use std::arch::x86_64::*;

/// The sums of a block's slots (0 to 7, 8 to 15) in AVX2: exact integers, so
/// those of [`super::block_min_plain`].
///
/// # Safety
/// AVX2.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn sums(v: &Block, pairs: &[i32; PAIRS]) -> [__m256i; 2] {
    // `Block` holds `2 * PAIRS` vectors of 16 values.
    let p = v.as_ptr() as *const __m256i;
    let mut a = [_mm256_setzero_si256(); 2];
    for (i, &qp) in pairs.iter().enumerate() {
        let q = _mm256_set1_epi32(qp);
        // Pair `i`'s slots 0 to 7 and 8 to 15: 16 values each.
        let d0 = _mm256_sub_epi16(_mm256_loadu_si256(p.add(2 * i)), q);
        let d1 = _mm256_sub_epi16(_mm256_loadu_si256(p.add(2 * i + 1)), q);
        a[0] = _mm256_add_epi32(a[0], _mm256_madd_epi16(d0, d0));
        a[1] = _mm256_add_epi32(a[1], _mm256_madd_epi16(d1, d1));
    }
    a
}

/// Whether every slot's sum reaches `thr`.
///
/// # Safety
/// AVX2.
#[target_feature(enable = "avx2")]
pub unsafe fn block_reaches(v: &Block, pairs: &[i32; PAIRS], thr: i32) -> bool {
    let a = sums(v, pairs);
    let t = _mm256_set1_epi32(thr);
    // A slot below `thr`: `thr > sum`.
    let below = _mm256_or_si256(_mm256_cmpgt_epi32(t, a[0]), _mm256_cmpgt_epi32(t, a[1]));
    _mm256_testz_si256(below, below) == 1
}

/// The smallest of a block's sums (for tests).
///
/// # Safety
/// AVX2.
#[cfg(test)]
#[target_feature(enable = "avx2")]
pub unsafe fn block_min(v: &Block, pairs: &[i32; PAIRS]) -> i32 {
    let a = sums(v, pairs);
    let mut out = [0i32; 2 * 8];
    _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, a[0]);
    _mm256_storeu_si256(out.as_mut_ptr().add(8) as *mut __m256i, a[1]);
    out.into_iter().min().unwrap_or(i32::MAX)
}
