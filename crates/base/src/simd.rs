//! Runtime selection of wider vector instructions for the crate's own elementwise
//! loops (the build targets baseline x86-64, see DESIGN.md "Portable speed").
//!
//! [`vectorized`] runs a closure inside a function compiled with AVX2 enabled when the
//! CPU has it, so the closure's loops are auto-vectorised 8 lanes wide; otherwise it
//! runs the closure as is. [`at`] does the same for a chosen [`Level`] (AVX-512 for
//! the k-d tree's leaf kernels). No fused multiply-add is enabled, so every path gives
//! bit-identical results.

/// Runs `f`, compiled for AVX2 when the CPU supports it.
#[inline(always)]
pub fn vectorized<R, F: FnOnce() -> R>(f: F) -> R {
    at(Level::Avx2, f)
}

/// A level of vector instructions for [`at`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// AVX-512F (16 `f32` lanes).
    Avx512,
    /// AVX2 (8 lanes).
    Avx2,
    /// The build's baseline instructions.
    Plain,
}

impl Level {
    /// The widest level this CPU supports.
    pub fn detect() -> Level {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Level::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Level::Avx2;
            }
        }
        Level::Plain
    }
}

/// Runs `f` compiled for `level` when the CPU supports it, else as is (write `f` as an
/// `#[inline(always)]` closure over `#[inline(always)]` code so it is compiled inside).
/// No fused multiply-add is enabled at any level, so every level gives the same bits.
#[inline(always)]
pub fn at<R, F: FnOnce() -> R>(level: Level, f: F) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if level == Level::Avx512 && std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            return unsafe { run_avx512(f) };
        }
        if level == Level::Avx2 && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { run_avx2(f) };
        }
    }
    let _ = level;
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<R, F: FnOnce() -> R>(f: F) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<R, F: FnOnce() -> R>(f: F) -> R {
    f()
}

/// `exp(x)` in plain `f32` arithmetic that auto-vectorises (no library call):
/// `x = n ln 2 + r` with `|r| <= ln 2 / 2`, a degree-6 Taylor polynomial for `e^r`
/// (truncation below 1.3e-7 relative), and `2^n` built from the exponent bits.
/// Inputs are clamped to `[-87, 88]`, so results stay finite and normal.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    // ln 2 split in a high part exact in f32 (few mantissa bits) and the remainder.
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    // Adding and subtracting 1.5 * 2^23 rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    let x = x.clamp(-87.0, 88.0);
    let shifted = x * LOG2E + ROUND;
    let n = shifted - ROUND;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // `shifted` is `ROUND + n` in a binade of unit spacing, so its bits minus ROUND's
    // are the integer `n` (in -126..=127 after the clamp): integer arithmetic only, no float-to-int
    // conversion (whose saturation checks do not vectorise well). A NaN input stays NaN
    // through `p`.
    let n_int = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let scale = f32::from_bits(n_int.wrapping_add(127) << 23);
    p * scale
}

/// `tanh(x) = 1 - 2 / (exp(2x) + 1)` over [`exp`] (absolute error below 3e-7).
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    1.0 - 2.0 / (exp(2.0 * x) + 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exponent built from the rounding constant's bits equals the one converted
    /// from the rounded float (the plain formula), bit for bit.
    #[test]
    fn exp_matches_the_float_to_int_exponent_formula() {
        fn plain(x: f32) -> f32 {
            let x = x.clamp(-87.0, 88.0);
            let n = (x * std::f32::consts::LOG2_E + 12_582_912.0) - 12_582_912.0;
            let r = (x - n * 0.693_145_75) - n * 1.428_606_8e-6;
            let mut p = 1.0 / 720.0;
            for c in [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0] {
                p = p * r + c;
            }
            p * f32::from_bits(((n as i32 + 127) as u32) << 23)
        }
        let mut x = -100.0f32;
        while x < 100.0 {
            assert_eq!(exp(x).to_bits(), plain(x).to_bits(), "exp({x})");
            x += 0.001_37;
        }
        for x in [
            -87.0,
            88.0,
            -86.999,
            87.999,
            -0.0,
            f32::MIN,
            f32::MAX,
            1e-30,
        ] {
            assert_eq!(exp(x).to_bits(), plain(x).to_bits(), "exp({x})");
        }
        assert!(exp(f32::NAN).is_nan());
        assert!(tanh(f32::NAN).is_nan());
    }

    #[test]
    fn exp_and_tanh_are_accurate() {
        let mut worst = 0.0f64;
        let mut x = -80.0f32;
        while x < 80.0 {
            let want = f64::from(x).exp();
            let got = f64::from(exp(x));
            worst = worst.max(((got - want) / want).abs());
            let t = f64::from(tanh(x / 8.0));
            assert!((t - (f64::from(x) / 8.0).tanh()).abs() < 3e-7, "tanh {x}");
            x += 0.0137;
        }
        assert!(worst < 4e-7, "relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1000.0) > 0.0 && exp(1000.0).is_finite());
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-50.0), -1.0);
    }
}
