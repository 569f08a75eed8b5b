//! Elsewhere: no AVX2 (the plain block check runs).

use super::{Block, PAIRS};
pub unsafe fn block_reaches(v: &Block, pairs: &[i32; PAIRS], thr: i32) -> bool {
    super::block_min_plain(v, pairs) >= thr
}
