//! Binary state for checkpoints: an [`Encoder`] that appends little-endian values to a
//! byte vector and a [`Decoder`] that reads them back, failing with a clear
//! `InvalidData` error (never a panic) on short or malformed input; and the CRC-32 that
//! guards a checkpoint file.
//!
//! Each part that carries state across episodes (the replay buffer, the explorers, the
//! environments' random streams, the loop itself) writes its own section with these;
//! The application's `runs::checkpoint` frames the sections into one versioned,
//! checksummed file.

use std::io;

use rand::SeedableRng as _;

use crate::rng::Rng;

/// Appends values to a byte vector.
#[derive(Debug, Default)]
pub struct Encoder {
    buf: Vec<u8>,
}

impl Encoder {
    /// An empty encoder.
    pub fn new() -> Self {
        Self::default()
    }

    /// The bytes written so far.
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// Bytes written so far.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// Whether nothing was written.
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// Raw bytes, no length prefix.
    pub fn raw(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }

    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.raw(&v.to_le_bytes());
    }

    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.raw(&v.to_le_bytes());
    }

    /// A `usize`, as `u64`.
    pub fn usize(&mut self, v: usize) {
        self.u64(v as u64);
    }

    /// A `bool`, as one byte.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// An `f64`, bit-exact (NaN and infinities included).
    pub fn f64(&mut self, v: f64) {
        self.raw(&v.to_le_bytes());
    }

    /// A length-prefixed byte string.
    pub fn bytes(&mut self, b: &[u8]) {
        self.usize(b.len());
        self.raw(b);
    }

    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }

    /// A length-prefixed `f32` slice.
    pub fn f32s(&mut self, x: &[f32]) {
        self.usize(x.len());
        self.buf.reserve(x.len() * 4);
        for v in x {
            self.raw(&v.to_le_bytes());
        }
    }

    /// A length-prefixed `f64` slice.
    pub fn f64s(&mut self, x: &[f64]) {
        self.usize(x.len());
        self.buf.reserve(x.len() * 8);
        for v in x {
            self.raw(&v.to_le_bytes());
        }
    }

    /// An optional `u64`.
    pub fn opt_u64(&mut self, v: Option<u64>) {
        self.bool(v.is_some());
        self.u64(v.unwrap_or(0));
    }

    /// A random stream's exact position (seed, stream, word position).
    pub fn rng(&mut self, r: &Rng) {
        self.raw(&r.get_seed());
        self.u64(r.get_stream());
        self.raw(&r.get_word_pos().to_le_bytes());
    }
}

/// Reads values written by an [`Encoder`], in the same order.
#[derive(Debug)]
pub struct Decoder<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'a str,
}

/// An `InvalidData` error with `msg`.
pub fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

impl<'a> Decoder<'a> {
    /// Reads `buf`; `what` names it in errors (e.g. "the replay section").
    pub fn new(buf: &'a [u8], what: &'a str) -> Self {
        Decoder { buf, pos: 0, what }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// Fails unless every byte was read (a section of another layout).
    pub fn finish(&self) -> io::Result<()> {
        if self.remaining() == 0 {
            Ok(())
        } else {
            Err(invalid(format!(
                "{}: {} bytes left over (written by another version or for other settings)",
                self.what,
                self.remaining()
            )))
        }
    }

    /// `n` raw bytes.
    pub fn raw(&mut self, n: usize) -> io::Result<&'a [u8]> {
        if n > self.remaining() {
            return Err(invalid(format!(
                "{} is truncated: {n} more bytes wanted at offset {}, {} left",
                self.what,
                self.pos,
                self.remaining()
            )));
        }
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self) -> io::Result<[u8; N]> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.raw(N)?);
        Ok(a)
    }

    /// A `u32`.
    pub fn u32(&mut self) -> io::Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    /// A `u64`.
    pub fn u64(&mut self) -> io::Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    /// A `usize` (written as `u64`).
    pub fn usize(&mut self) -> io::Result<usize> {
        let v = self.u64()?;
        usize::try_from(v).map_err(|_| invalid(format!("{}: length {v} is too large", self.what)))
    }

    /// A `usize` that must equal `want` (a dimension, a capacity); `name` names it.
    pub fn expect_usize(&mut self, name: &str, want: usize) -> io::Result<()> {
        let got = self.usize()?;
        if got == want {
            Ok(())
        } else {
            Err(invalid(format!(
                "{}: {name} is {got} in the checkpoint, {want} here",
                self.what
            )))
        }
    }

    /// A `bool`.
    pub fn bool(&mut self) -> io::Result<bool> {
        match self.raw(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(invalid(format!("{}: {b} is not a boolean byte", self.what))),
        }
    }

    /// An `f64`.
    pub fn f64(&mut self) -> io::Result<f64> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// A length prefix, checked against the bytes left (`width` bytes per element), so
    /// a corrupted length cannot ask for a huge allocation.
    fn len_of(&mut self, width: usize) -> io::Result<usize> {
        let n = self.usize()?;
        if n.checked_mul(width).is_none_or(|b| b > self.remaining()) {
            return Err(invalid(format!(
                "{} is truncated: {n} elements announced, {} bytes left",
                self.what,
                self.remaining()
            )));
        }
        Ok(n)
    }

    /// A length-prefixed byte string.
    pub fn bytes(&mut self) -> io::Result<&'a [u8]> {
        let n = self.len_of(1)?;
        self.raw(n)
    }

    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self) -> io::Result<String> {
        let b = self.bytes()?;
        String::from_utf8(b.to_vec())
            .map_err(|_| invalid(format!("{}: a name is not UTF-8", self.what)))
    }

    /// A length-prefixed `f32` vector.
    pub fn f32s(&mut self) -> io::Result<Vec<f32>> {
        let n = self.len_of(4)?;
        let b = self.raw(n * 4)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// A length-prefixed `f32` vector of exactly `want` values (`name` names it).
    pub fn f32s_of(&mut self, name: &str, want: usize) -> io::Result<Vec<f32>> {
        let v = self.f32s()?;
        self.exactly(name, v, want)
    }

    /// `v` when it holds `want` values, else an error naming `name`.
    fn exactly<T>(&self, name: &str, v: Vec<T>, want: usize) -> io::Result<Vec<T>> {
        if v.len() != want {
            return Err(invalid(format!(
                "{}: {name} holds {} values in the checkpoint, {want} here",
                self.what,
                v.len()
            )));
        }
        Ok(v)
    }

    /// A length-prefixed `f64` vector.
    pub fn f64s(&mut self) -> io::Result<Vec<f64>> {
        let n = self.len_of(8)?;
        let b = self.raw(n * 8)?;
        Ok(b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }

    /// A length-prefixed `f64` vector of exactly `want` values (`name` names it).
    pub fn f64s_of(&mut self, name: &str, want: usize) -> io::Result<Vec<f64>> {
        let v = self.f64s()?;
        self.exactly(name, v, want)
    }

    /// An optional `u64`.
    pub fn opt_u64(&mut self) -> io::Result<Option<u64>> {
        let some = self.bool()?;
        let v = self.u64()?;
        Ok(some.then_some(v))
    }

    /// A random stream at its saved position.
    pub fn rng(&mut self) -> io::Result<Rng> {
        let seed: [u8; 32] = self.array()?;
        let stream = self.u64()?;
        let pos = u128::from_le_bytes(self.array()?);
        let mut r = Rng::from_seed(seed);
        r.set_stream(stream);
        r.set_word_pos(pos);
        Ok(r)
    }
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as zlib and PNG compute it.
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !0u32;
    for &b in bytes {
        c = TABLE[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8);
    }
    !c
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn crc32_matches_the_standard_check_values() {
        // The CRC catalogue's check value for "123456789", the empty input, and the
        // value zlib's `crc32` gives for the pangram.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(
            crc32(b"The quick brown fox jumps over the lazy dog"),
            0x414F_A339
        );
    }

    #[test]
    fn values_round_trip_bit_exactly() {
        let mut r = crate::rng::stream(3, "x");
        let _: u64 = r.gen();
        let mut e = Encoder::new();
        e.u32(7);
        e.usize(12345);
        e.bool(true);
        e.f64(f64::NAN);
        e.f64(-0.0);
        e.str("doie");
        e.f32s(&[1.5, f32::INFINITY, -3.25]);
        e.f64s(&[0.1, 1e-300]);
        e.opt_u64(None);
        e.opt_u64(Some(9));
        e.rng(&r);
        let b = e.into_bytes();
        let mut d = Decoder::new(&b, "test");
        assert_eq!(d.u32().unwrap(), 7);
        assert_eq!(d.usize().unwrap(), 12345);
        assert!(d.bool().unwrap());
        assert!(d.f64().unwrap().is_nan());
        assert_eq!(d.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(d.str().unwrap(), "doie");
        assert_eq!(d.f32s().unwrap(), vec![1.5, f32::INFINITY, -3.25]);
        assert_eq!(d.f64s().unwrap(), vec![0.1, 1e-300]);
        assert_eq!(d.opt_u64().unwrap(), None);
        assert_eq!(d.opt_u64().unwrap(), Some(9));
        let mut back = d.rng().unwrap();
        d.finish().unwrap();
        for _ in 0..10 {
            assert_eq!(back.gen::<u64>(), r.gen::<u64>());
        }
    }

    #[test]
    fn short_or_corrupt_input_is_an_error_not_a_panic() {
        let mut e = Encoder::new();
        e.f32s(&[1.0, 2.0, 3.0]);
        let b = e.into_bytes();
        for cut in 0..b.len() {
            let mut d = Decoder::new(&b[..cut], "cut");
            let err = d.f32s().unwrap_err();
            assert!(err.to_string().contains("cut is truncated"), "{err}");
        }
        // A length prefix far beyond the data does not allocate.
        let mut e = Encoder::new();
        e.u64(u64::MAX / 2);
        let b = e.into_bytes();
        assert!(Decoder::new(&b, "huge").f64s().is_err());
        let mut d = Decoder::new(&[2u8], "flag");
        assert!(d.bool().unwrap_err().to_string().contains("not a boolean"));
        let mut d = Decoder::new(&[0u8, 1], "rest");
        d.bool().unwrap();
        assert!(d.finish().unwrap_err().to_string().contains("1 bytes left"));
    }
}
