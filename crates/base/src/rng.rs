//! Seeding: every random stream of a run is derived from the run's seed and a stream
//! name, so that adding a new consumer of randomness does not shift the others.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The random number generator used everywhere in the crate.
pub type Rng = ChaCha8Rng;

/// A generator for the named stream of a run with the given seed.
///
/// The stream name is hashed (FNV-1a, stable across platforms and Rust versions) and
/// mixed with the seed, so `stream(7, "env")` and `stream(7, "agent")` are independent.
pub fn stream(seed: u64, name: &str) -> Rng {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    Rng::seed_from_u64(splitmix(seed ^ splitmix(h)))
}

/// SplitMix64 finaliser: a cheap bijective mixer of 64-bit values.
pub fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A standard normal draw (Box-Muller, one draw from two uniforms).
pub fn normal(rng: &mut Rng) -> f64 {
    use rand::Rng as _;
    let u1: f64 = rng.gen_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(1, "env").gen();
        let b: u64 = stream(1, "env").gen();
        let c: u64 = stream(1, "agent").gen();
        let d: u64 = stream(2, "env").gen();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
