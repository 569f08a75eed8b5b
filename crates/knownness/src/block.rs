//! The point block: [`LEAF`] points stored dimension-major (coordinate `d` of slot `l`
//! at `d * LEAF + l`), so that one vector operation covers a coordinate of every
//! point. The k-d tree's leaves ([`super::tree`]) and their sketches
//! ([`super::sketch`]) share it.

/// Points per block.
pub const LEAF: usize = 16;
