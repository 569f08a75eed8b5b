//! Knownness kernels `beta(d)`: functions of a (scaled, approximate) distance `d >= 0`
//! with `beta(0) = 1` that decrease monotonically towards 0 (paper eq. 5 and 7).
//!
//! The paper uses the polynomial kernel `1 / (1 + (d/d0)^2)`; the authors' release also
//! offers the others listed in [`Kernel`]. All take the lengthscale `d0 > 0`.

use std::fmt;
use std::str::FromStr;

/// A knownness kernel. Parse one from its name with [`str::parse`].
/// Serialised as its name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Kernel {
    /// `1 / (1 + (d/d0)^2)` (paper eq. 7; the default). Name `polynomial`.
    #[default]
    Polynomial,
    /// `exp(-d/d0)`. Name `exponential`.
    Exponential,
    /// `exp(-(d/d0)^2)`. Name `normal`.
    Normal,
    /// `(1 + d/d0)^-2`. Name `inverse-square`.
    InverseSquare,
    /// `(1 + d/d0)^-1`. Name `inverse`.
    Inverse,
    /// `1` when `d <= d0`, else `0`. Name `step`.
    Step,
    /// The release's step kernel, kept for comparison only: it returns `0` when
    /// `d <= d0` and `1` farther away, i.e. it is inverted (a bug: far-away
    /// state-actions count as known, so optimism vanishes where it matters). Name
    /// `step-release`.
    StepRelease,
}

/// Every kernel with its name, in the order error messages list them.
pub const KERNELS: &[(&str, Kernel)] = &[
    ("polynomial", Kernel::Polynomial),
    ("exponential", Kernel::Exponential),
    ("normal", Kernel::Normal),
    ("inverse-square", Kernel::InverseSquare),
    ("inverse", Kernel::Inverse),
    ("step", Kernel::Step),
    ("step-release", Kernel::StepRelease),
];

impl doie_base::choice::Choice for Kernel {
    const WHAT: &'static str = "kernel";
    fn all() -> &'static [(&'static str, Self)] {
        KERNELS
    }
}

impl Kernel {
    /// The kernel's name (the string [`str::parse`] accepts).
    pub fn name(self) -> &'static str {
        KERNELS
            .iter()
            .find(|(_, k)| *k == self)
            .map(|(n, _)| *n)
            .unwrap_or("polynomial")
    }

    /// `beta(d)` for lengthscale `d0 > 0`. A non-finite or negative `d` is treated as
    /// "infinitely far" (`+inf` and NaN give the far limit, 0 for every kernel but
    /// `step-release`); negative distances do not arise from a [`crate::CoveringSet`].
    #[inline]
    pub fn eval(self, d: f32, d0: f32) -> f32 {
        if d.is_nan() {
            return self.eval(f32::INFINITY, d0);
        }
        let u = d / d0;
        match self {
            Kernel::Polynomial => 1.0 / (1.0 + u * u),
            Kernel::Exponential => (-u).exp(),
            Kernel::Normal => (-(u * u)).exp(),
            Kernel::InverseSquare => {
                let v = 1.0 + u;
                1.0 / (v * v)
            }
            Kernel::Inverse => 1.0 / (1.0 + u),
            Kernel::Step => {
                if d <= d0 {
                    1.0
                } else {
                    0.0
                }
            }
            Kernel::StepRelease => {
                if d <= d0 {
                    0.0
                } else {
                    1.0
                }
            }
        }
    }
}

impl Kernel {
    /// The distance at which a non-increasing kernel falls to `k` (`0 < k < 1`): the
    /// kernel is above `k` nearer than that (for `step`: at most `d0` away, the edge
    /// of its support), in exact arithmetic. `None` for `step-release`, which grows
    /// with the distance, and for `k` outside `(0, 1)`.
    pub(crate) fn distance_at(self, k: f64, d0: f64) -> Option<f64> {
        if !(k > 0.0 && k < 1.0) {
            return None;
        }
        let u = match self {
            Kernel::Polynomial => (1.0 / k - 1.0).sqrt(),
            Kernel::Exponential => -k.ln(),
            Kernel::Normal => (-k.ln()).sqrt(),
            Kernel::InverseSquare => 1.0 / k.sqrt() - 1.0,
            Kernel::Inverse => 1.0 / k - 1.0,
            Kernel::Step => 1.0,
            Kernel::StepRelease => return None,
        };
        Some(u * d0)
    }
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<String> for Kernel {
    type Error = doie_base::choice::UnknownChoice;

    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl From<Kernel> for String {
    fn from(k: Kernel) -> String {
        k.name().to_string()
    }
}

impl FromStr for Kernel {
    type Err = doie_base::choice::UnknownChoice;

    /// The exact name (as in settings files): one parser, [`doie_base::choice::Choice`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        <Kernel as doie_base::choice::Choice>::parse_choice(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROPER: [Kernel; 6] = [
        Kernel::Polynomial,
        Kernel::Exponential,
        Kernel::Normal,
        Kernel::InverseSquare,
        Kernel::Inverse,
        Kernel::Step,
    ];

    #[test]
    fn one_at_zero_and_monotone_to_zero() {
        for k in PROPER {
            for d0 in [0.05f32, 0.3, 1.0, 7.0] {
                assert_eq!(k.eval(0.0, d0), 1.0, "{k} at 0");
                let mut prev = 1.0f32;
                for i in 1..2000 {
                    let d = i as f32 * d0 * 0.01;
                    let v = k.eval(d, d0);
                    assert!(v <= prev, "{k} rises at d={d}: {prev} -> {v}");
                    assert!((0.0..=1.0).contains(&v));
                    prev = v;
                }
                assert!(k.eval(1e6 * d0, d0) < 1e-5, "{k} far away");
                assert_eq!(k.eval(f32::INFINITY, d0), 0.0, "{k} at inf");
                assert_eq!(k.eval(f32::NAN, d0), 0.0, "{k} at NaN");
            }
        }
    }

    #[test]
    fn closed_forms() {
        // Values worked by hand at d = d0 (u = 1) and d = 2 d0 (u = 2).
        let d0 = 0.3f32;
        let cases = [
            (Kernel::Polynomial, 0.5, 0.2),
            (Kernel::Exponential, (-1.0f32).exp(), (-2.0f32).exp()),
            (Kernel::Normal, (-1.0f32).exp(), (-4.0f32).exp()),
            (Kernel::InverseSquare, 0.25, 1.0 / 9.0),
            (Kernel::Inverse, 0.5, 1.0 / 3.0),
            (Kernel::Step, 1.0, 0.0),
            (Kernel::StepRelease, 0.0, 1.0),
        ];
        for (k, at1, at2) in cases {
            assert!((k.eval(d0, d0) - at1).abs() < 1e-6, "{k} at d0");
            assert!((k.eval(2.0 * d0, d0) - at2).abs() < 1e-6, "{k} at 2 d0");
        }
        // The release's step kernel is the inverse of the correct one.
        assert_eq!(Kernel::StepRelease.eval(0.0, 1.0), 0.0);
        assert_eq!(Kernel::StepRelease.eval(5.0, 1.0), 1.0);
    }

    #[test]
    fn distance_at_inverts_each_kernel() {
        for k in PROPER {
            for d0 in [0.05f64, 0.3, 1.0, 7.0] {
                for level in [1e-4, 0.01, 0.2, 0.5, 0.9, 0.999] {
                    let r = k.distance_at(level, d0).expect("non-increasing");
                    // Nearer than r the kernel is above the level, farther at most it.
                    let (near, far) = ((r * 0.999) as f32, (r * 1.001 + 1e-9) as f32);
                    assert!(f64::from(k.eval(near, d0 as f32)) > level, "{k} near {r}");
                    assert!(f64::from(k.eval(far, d0 as f32)) <= level, "{k} far {r}");
                    if k != Kernel::Step {
                        let at = f64::from(k.eval(r as f32, d0 as f32));
                        assert!((at - level).abs() < 1e-5, "{k} at {r}: {at} vs {level}");
                    }
                }
            }
            assert_eq!(k.distance_at(0.0, 1.0), None);
            assert_eq!(k.distance_at(1.0, 1.0), None);
            assert_eq!(k.distance_at(f64::NAN, 1.0), None);
        }
        assert_eq!(Kernel::StepRelease.distance_at(0.5, 1.0), None);
    }

    #[test]
    fn names_round_trip_and_errors_list_names() {
        for (n, k) in KERNELS {
            assert_eq!(n.parse::<Kernel>().unwrap(), *k);
            assert_eq!(k.to_string(), *n);
        }
        // Names are exact, as in settings files.
        assert!("Step_Release".parse::<Kernel>().is_err());
        let e = "gaussian".parse::<Kernel>().unwrap_err().to_string();
        assert!(e.contains("gaussian") && e.contains("polynomial") && e.contains("step-release"));
    }
}
