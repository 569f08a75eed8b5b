//! The TD3 checkpoint format, little-endian: the magic bytes `DOIETD3_`, the version
//! (`u32`, 1), `obs_dim`, `act_dim`, `hidden`, `critic_layers` (`u64` each, which must
//! match the loading agent), the update count (`u64`), the target-noise stream (32
//! seed bytes, stream `u64`, word position `u128`), then for the first critic, the
//! second and the actor: parameters, target parameters and RMSprop square averages
//! (`f32` each). A failed load leaves the agent untouched.

use std::io::{self, Read, Write};

use rand::SeedableRng as _;

use super::Td3;
use crate::rng::Rng;

const MAGIC: &[u8; 8] = b"DOIETD3_";
const VERSION: u32 = 1;

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

fn read_exact(r: &mut dyn Read, b: &mut [u8]) -> io::Result<()> {
    r.read_exact(b).map_err(|e| {
        if e.kind() == io::ErrorKind::UnexpectedEof {
            invalid("TD3 checkpoint is truncated".into())
        } else {
            e
        }
    })
}

fn read_u64(r: &mut dyn Read) -> io::Result<u64> {
    let mut b = [0u8; 8];
    read_exact(r, &mut b)?;
    Ok(u64::from_le_bytes(b))
}

impl Td3 {
    pub(super) fn write_checkpoint(&self, w: &mut dyn Write) -> io::Result<()> {
        let c = &self.cfg;
        w.write_all(MAGIC)?;
        w.write_all(&VERSION.to_le_bytes())?;
        for v in [c.obs_dim, c.act_dim, c.hidden, c.critic_layers] {
            w.write_all(&(v as u64).to_le_bytes())?;
        }
        w.write_all(&self.updates.to_le_bytes())?;
        w.write_all(&self.noise_rng.get_seed())?;
        w.write_all(&self.noise_rng.get_stream().to_le_bytes())?;
        w.write_all(&self.noise_rng.get_word_pos().to_le_bytes())?;
        let mut buf = Vec::new();
        for net in [&self.c1, &self.c2, &self.pi] {
            for x in [&net.p, &net.t, &net.opt.square_avg] {
                buf.clear();
                for v in x.iter() {
                    buf.extend_from_slice(&v.to_le_bytes());
                }
                w.write_all(&buf)?;
            }
        }
        Ok(())
    }

    pub(super) fn read_checkpoint(&mut self, r: &mut dyn Read) -> io::Result<()> {
        let mut magic = [0u8; 8];
        read_exact(r, &mut magic)?;
        if &magic != MAGIC {
            return Err(invalid("not a TD3 checkpoint (bad magic bytes)".into()));
        }
        let mut v = [0u8; 4];
        read_exact(r, &mut v)?;
        let version = u32::from_le_bytes(v);
        if version != VERSION {
            return Err(invalid(format!(
                "TD3 checkpoint version {version} is not supported (expected {VERSION})"
            )));
        }
        let c = &self.cfg;
        let names = ["obs_dim", "act_dim", "hidden", "critic_layers"];
        for (name, want) in names
            .iter()
            .zip([c.obs_dim, c.act_dim, c.hidden, c.critic_layers])
        {
            let got = read_u64(r)?;
            if got != want as u64 {
                return Err(invalid(format!(
                    "TD3 checkpoint has {name} = {got}, this agent has {want}"
                )));
            }
        }
        let updates = read_u64(r)?;
        let mut seed = [0u8; 32];
        read_exact(r, &mut seed)?;
        let stream = read_u64(r)?;
        let mut pos = [0u8; 16];
        read_exact(r, &mut pos)?;
        let mut nets = [self.c1.clone(), self.c2.clone(), self.pi.clone()];
        for net in nets.iter_mut() {
            for x in [&mut net.p, &mut net.t, &mut net.opt.square_avg] {
                let mut b = vec![0u8; x.len() * 4];
                read_exact(r, &mut b)?;
                for (v, c) in x.iter_mut().zip(b.chunks_exact(4)) {
                    *v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                }
            }
        }
        let [c1, c2, pi] = nets;
        (self.c1, self.c2, self.pi, self.updates) = (c1, c2, pi, updates);
        let mut rng = Rng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(u128::from_le_bytes(pos));
        self.noise_rng = rng;
        Ok(())
    }
}
