//! The RBFDQN checkpoint format, written by [`Agent::save`] and read by
//! [`Agent::load`], all integers and floats little-endian:
//!
//! 1. the magic bytes `DOIERBFQ` and the format version (`u32`, 1);
//! 2. `obs_dim`, `act_dim`, `hidden`, `value_layers`, `centroids` (`u64` each), then
//!    the value and location parameter counts (`u64` each), which must match the
//!    loading agent;
//! 3. the update count (`u64`) and the dropout stream position (32 seed bytes, the
//!    stream `u64`, the word position `u128`), so a restored agent continues
//!    bit-identically;
//! 4. the online value and location parameters, the target value and location
//!    parameters, and the RMSprop square averages of the value and location groups
//!    (`f32` each).
//!
//! A failed load leaves the agent untouched.
//!
//! [`Agent::save`]: crate::agent::Agent::save
//! [`Agent::load`]: crate::agent::Agent::load

use std::io::{self, Read, Write};

use rand::SeedableRng as _;

use super::networks::Params;
use super::Rbfdqn;
use crate::rng::Rng;

/// Magic bytes of a checkpoint.
const MAGIC: &[u8; 8] = b"DOIERBFQ";
/// Checkpoint format version.
const VERSION: u32 = 1;

impl Rbfdqn {
    /// Writes the checkpoint.
    pub(super) fn write_checkpoint(&self, w: &mut dyn Write) -> io::Result<()> {
        let c = &self.cfg;
        w.write_all(MAGIC)?;
        w.write_all(&VERSION.to_le_bytes())?;
        for v in [c.obs_dim, c.act_dim, c.hidden, c.value_layers, c.centroids] {
            w.write_all(&(v as u64).to_le_bytes())?;
        }
        w.write_all(&(self.online.value.len() as u64).to_le_bytes())?;
        w.write_all(&(self.online.loc.len() as u64).to_le_bytes())?;
        w.write_all(&self.updates.to_le_bytes())?;
        // Dropout stream position, so a restored agent continues bit-identically.
        w.write_all(&self.dropout_rng.get_seed())?;
        w.write_all(&self.dropout_rng.get_stream().to_le_bytes())?;
        w.write_all(&self.dropout_rng.get_word_pos().to_le_bytes())?;
        for buf in [
            &self.online.value,
            &self.online.loc,
            &self.target.value,
            &self.target.loc,
            &self.value_opt.square_avg,
            &self.loc_opt.square_avg,
        ] {
            write_f32s(w, buf)?;
        }
        Ok(())
    }

    /// Reads a checkpoint written by [`Rbfdqn::write_checkpoint`] for the same
    /// architecture; changes nothing on error.
    pub(super) fn read_checkpoint(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)?;
        if &magic != MAGIC {
            return Err(invalid("not an RBFDQN checkpoint (bad magic bytes)".into()));
        }
        let version = read_u32(r)?;
        if version != VERSION {
            return Err(invalid(format!(
                "RBFDQN checkpoint version {version} is not supported (expected {VERSION})"
            )));
        }
        let c = &self.cfg;
        let names = ["obs_dim", "act_dim", "hidden", "value_layers", "centroids"];
        let want = [c.obs_dim, c.act_dim, c.hidden, c.value_layers, c.centroids];
        for (name, want) in names.iter().zip(want) {
            let got = read_u64(r)?;
            if got != want as u64 {
                return Err(invalid(format!(
                    "RBFDQN checkpoint has {name} = {got}, this agent has {want}"
                )));
            }
        }
        let (nv, nl) = (self.online.value.len(), self.online.loc.len());
        let (got_v, got_l) = (read_u64(r)?, read_u64(r)?);
        if got_v != nv as u64 || got_l != nl as u64 {
            return Err(invalid(format!(
                "RBFDQN checkpoint holds {got_v} + {got_l} parameters, this agent has {nv} + {nl}"
            )));
        }
        let updates = read_u64(r)?;
        let mut seed = [0u8; 32];
        r.read_exact(&mut seed)?;
        let stream = read_u64(r)?;
        let mut pos = [0u8; 16];
        r.read_exact(&mut pos)?;
        let word_pos = u128::from_le_bytes(pos);
        let mut bufs = [
            vec![0.0f32; nv],
            vec![0.0f32; nl],
            vec![0.0f32; nv],
            vec![0.0f32; nl],
            vec![0.0f32; nv],
            vec![0.0f32; nl],
        ];
        for b in bufs.iter_mut() {
            read_f32s(r, b)?;
        }
        let [vp, lp, vt, lt, vs, ls] = bufs;
        self.online = Params { value: vp, loc: lp };
        self.target = Params { value: vt, loc: lt };
        self.value_opt.square_avg = vs;
        self.loc_opt.square_avg = ls;
        self.updates = updates;
        let mut rng = Rng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(word_pos);
        self.dropout_rng = rng;
        Ok(())
    }
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

fn map_eof(e: io::Error) -> io::Error {
    if e.kind() == io::ErrorKind::UnexpectedEof {
        invalid("RBFDQN checkpoint is truncated".into())
    } else {
        e
    }
}

fn read_u32(r: &mut dyn Read) -> io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b).map_err(map_eof)?;
    Ok(u32::from_le_bytes(b))
}

fn read_u64(r: &mut dyn Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    r.read_exact(&mut b).map_err(map_eof)?;
    Ok(u64::from_le_bytes(b))
}

fn write_f32s(w: &mut dyn Write, x: &[f32]) -> io::Result<()> {
    let mut buf = Vec::with_capacity(x.len() * 4);
    for v in x {
        buf.extend_from_slice(&v.to_le_bytes());
    }
    w.write_all(&buf)
}

fn read_f32s(r: &mut dyn Read, x: &mut [f32]) -> io::Result<()> {
    let mut buf = vec![0u8; x.len() * 4];
    r.read_exact(&mut buf).map_err(map_eof)?;
    for (v, b) in x.iter_mut().zip(buf.chunks_exact(4)) {
        *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    }
    Ok(())
}
