//! Elsewhere: no AVX2 (the plain kernels run).

pub fn available() -> bool {
    false
}
pub unsafe fn leaf_one(b: &[f32], i: &[u32], q: &[f32], best: &mut (f32, usize)) {
    super::leaf_one(b, i, q, best)
}
pub unsafe fn leaf_range(b: &[f32], i: &[u32], q: &[f32], r2: f32, out: &mut Vec<(f32, u32)>) {
    super::leaf_range(b, i, q, r2, out)
}
pub unsafe fn leaf_group(
    b: &[f32],
    i: &[u32],
    d: usize,
    o: usize,
    qs: &[f32],
    best: &mut [(f32, usize)],
    active: u64,
) {
    super::leaf_group(b, i, d, o, qs, best, active)
}
