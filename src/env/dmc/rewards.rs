//! The two cases of dm_control's `rewards.tolerance` that the four tasks use.
//!
//! `tolerance(x, bounds, margin, sigmoid, value_at_margin)` is 1 inside the inclusive
//! bounds; outside, with `margin == 0` it is 0, otherwise a sigmoid of the distance to
//! the nearest bound divided by the margin. Only the margin-0 indicator and the
//! `quadratic` sigmoid with `value_at_margin = 0` (hopper's small-control term) occur.

/// `tolerance(x, bounds=(lower, upper), margin=0)`: 1 if `lower <= x <= upper`, else 0.
pub fn indicator(x: f64, lower: f64, upper: f64) -> f64 {
    if lower <= x && x <= upper {
        1.0
    } else {
        0.0
    }
}

/// `tolerance(x, bounds=(0, 0), margin, sigmoid='quadratic', value_at_margin=0)`:
/// `1 - (x / margin)^2` while `|x| < margin`, else 0 (and 1 at exactly 0).
pub fn quadratic_around_zero(x: f64, margin: f64) -> f64 {
    if x == 0.0 {
        return 1.0;
    }
    // The distance to the bounds (0, 0) is |x|; value_at_margin = 0 gives scale 1.
    let d = x.abs() / margin;
    if d < 1.0 {
        1.0 - d * d
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indicator_is_inclusive() {
        assert_eq!(indicator(0.2, 0.0, 0.2), 1.0);
        assert_eq!(indicator(0.0, 0.0, 0.2), 1.0);
        assert_eq!(indicator(0.2000001, 0.0, 0.2), 0.0);
        assert_eq!(indicator(-1e-12, 0.0, 0.2), 0.0);
    }

    #[test]
    fn quadratic_matches_hand_values() {
        assert_eq!(quadratic_around_zero(0.0, 1.0), 1.0);
        assert!((quadratic_around_zero(0.5, 1.0) - 0.75).abs() < 1e-15);
        assert!((quadratic_around_zero(-0.5, 1.0) - 0.75).abs() < 1e-15);
        assert_eq!(quadratic_around_zero(1.0, 1.0), 0.0);
        assert_eq!(quadratic_around_zero(-3.0, 1.0), 0.0);
    }
}
