//! The replay memory as bytes, so that a resumed run continues with exactly the memory an
//! uninterrupted run would have (Dopamine-style checkpoints do the same).
//!
//! Layout (little endian): magic `CRPLAY01`, then u64 kind (0 uniform, 1 prioritized),
//! capacity, n_in, slots, len, next; f64 max_priority; then the first `len` entries of
//! obs (f32 × n_in), next_obs (f32 × n_in), reward (f32), terminated (u8), actions
//! (u16 × slots) and, for prioritized replay, the sum tree's leaves (f64). Inner nodes
//! are a pure function of the leaves and are rebuilt.
use super::{Replay, Storage, SumTree};

const MAGIC: &[u8; 8] = b"CRPLAY01";

#[derive(Debug, thiserror::Error)]
#[error("replay memory snapshot: {0}")]
pub struct SnapshotError(pub String);

fn put(out: &mut Vec<u8>, v: u64) {
    out.extend_from_slice(&v.to_le_bytes());
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| SnapshotError("truncated".into()))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, SnapshotError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f32s(&mut self, n: usize, out: &mut [f32]) -> Result<(), SnapshotError> {
        let raw = self.take(
            n.checked_mul(4)
                .ok_or_else(|| SnapshotError("size".into()))?,
        )?;
        for (d, c) in out[..n].iter_mut().zip(raw.chunks_exact(4)) {
            *d = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Ok(())
    }
}

impl Storage {
    fn write_into(&self, out: &mut Vec<u8>) {
        let (n, s, len) = (self.n_in, self.slots, self.len);
        for v in &self.obs[..len * n] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in &self.next_obs[..len * n] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in &self.reward[..len] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.terminated[..len]);
        for v in &self.actions[..len * s] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }

    fn read_from(&mut self, r: &mut Reader, len: usize, next: usize) -> Result<(), SnapshotError> {
        let (n, s) = (self.n_in, self.slots);
        r.f32s(len * n, &mut self.obs)?;
        r.f32s(len * n, &mut self.next_obs)?;
        r.f32s(len, &mut self.reward)?;
        self.terminated[..len].copy_from_slice(r.take(len)?);
        let raw = r.take(len * s * 2)?;
        for (d, c) in self.actions[..len * s].iter_mut().zip(raw.chunks_exact(2)) {
            *d = u16::from_le_bytes([c[0], c[1]]);
        }
        self.len = len;
        self.next = next;
        Ok(())
    }
}

impl SumTree {
    /// Replace every leaf (the first `leaves.len()`; the rest 0) and rebuild the sums.
    pub fn set_leaves(&mut self, leaves: &[f64]) {
        let cap2 = self.cap2;
        self.nodes.iter_mut().for_each(|v| *v = 0.0);
        self.nodes[cap2..cap2 + leaves.len()].copy_from_slice(leaves);
        for k in (1..cap2).rev() {
            self.nodes[k] = self.nodes[2 * k] + self.nodes[2 * k + 1];
        }
    }
}

impl Replay {
    fn storage(&self) -> &Storage {
        match self {
            Replay::Uniform(r) => &r.storage,
            Replay::Prioritized(r) => &r.storage,
        }
    }

    /// The memory as bytes (see the module doc).
    pub fn to_bytes(&self) -> Vec<u8> {
        let st = self.storage();
        let mut out =
            Vec::with_capacity(64 + st.len * Storage::bytes_per_transition(st.n_in, st.slots));
        out.extend_from_slice(MAGIC);
        put(&mut out, matches!(self, Replay::Prioritized(_)) as u64);
        for v in [st.capacity, st.n_in, st.slots, st.len, st.next] {
            put(&mut out, v as u64);
        }
        let maxp = match self {
            Replay::Prioritized(r) => r.max_priority,
            Replay::Uniform(_) => 1.0,
        };
        out.extend_from_slice(&maxp.to_le_bytes());
        st.write_into(&mut out);
        if let Replay::Prioritized(r) = self {
            for i in 0..st.len {
                out.extend_from_slice(&r.tree.get(i).to_le_bytes());
            }
        }
        out
    }

    /// Restore a memory written by [`to_bytes`](Self::to_bytes) into this one, which must
    /// have the same kind, capacity, input size and action slots.
    pub fn restore(&mut self, bytes: &[u8]) -> Result<(), SnapshotError> {
        let mut r = Reader { b: bytes, at: 0 };
        if r.take(8)? != MAGIC {
            return Err(SnapshotError("not a replay snapshot".into()));
        }
        let kind = r.u64()?;
        let mut head = [0usize; 5];
        for h in head.iter_mut() {
            *h = r.u64()? as usize;
        }
        let [capacity, n_in, slots, len, next] = head;
        let maxp = f64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes"));
        let st = self.storage();
        let want = (
            matches!(self, Replay::Prioritized(_)) as u64,
            st.capacity,
            st.n_in,
            st.slots,
        );
        if (kind, capacity, n_in, slots) != want {
            return Err(SnapshotError(format!(
                "written for (kind {kind}, capacity {capacity}, inputs {n_in}, slots {slots}), this agent has (kind {}, capacity {}, inputs {}, slots {})",
                want.0, want.1, want.2, want.3
            )));
        }
        if len > capacity || next >= capacity.max(1) || (len < capacity && next != len) {
            return Err(SnapshotError(format!(
                "bad fill ({len} of {capacity}, next {next})"
            )));
        }
        match self {
            Replay::Uniform(u) => u.storage.read_from(&mut r, len, next)?,
            Replay::Prioritized(p) => {
                p.storage.read_from(&mut r, len, next)?;
                let raw = r.take(len * 8)?;
                let leaves: Vec<f64> = raw
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect();
                if leaves.iter().any(|v| !(v.is_finite() && *v >= 0.0)) || !maxp.is_finite() {
                    return Err(SnapshotError("non-finite priority".into()));
                }
                p.tree.set_leaves(&leaves);
                p.max_priority = maxp;
            }
        }
        if r.at != bytes.len() {
            return Err(SnapshotError("trailing bytes".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::replay::{ReplayConfig, ReplayKind, Transition};
    use rand::SeedableRng;

    fn fill(r: &mut Replay, n: usize) {
        for i in 0..n {
            let o = [i as f32, 1.0, -2.0];
            let no = [i as f32 + 0.5, 0.0, 3.0];
            r.push(&Transition {
                obs: &o,
                actions: &[i % 7, 3],
                reward: i as f32 * 0.1,
                next_obs: &no,
                terminated: i % 5 == 0,
            });
        }
    }

    #[test]
    fn a_restored_memory_samples_exactly_like_the_original() {
        for kind in [ReplayKind::Uniform, ReplayKind::Prioritized] {
            for n in [0usize, 5, 13, 40] {
                let cfg = ReplayConfig {
                    kind,
                    capacity: 16,
                    ..Default::default()
                };
                let mut a = Replay::new(&cfg, 3, 2);
                fill(&mut a, n);
                if let Replay::Prioritized(p) = &mut a {
                    if n > 0 {
                        p.update_priorities(&[0, 1], &[2.5, 0.25]);
                    }
                }
                let bytes = a.to_bytes();
                let mut b = Replay::new(&cfg, 3, 2);
                b.restore(&bytes).unwrap();
                assert_eq!(a.to_bytes(), bytes);
                assert_eq!(b.to_bytes(), bytes, "{kind:?} {n}");
                if n > 0 {
                    let mut r1 = rand_chacha::ChaCha8Rng::seed_from_u64(3);
                    let mut r2 = r1.clone();
                    let (mut x, mut y) = (Default::default(), Default::default());
                    a.sample_into(8, 0.5, &mut r1, &mut x);
                    b.sample_into(8, 0.5, &mut r2, &mut y);
                    assert_eq!(x, y);
                }
                // A snapshot of another shape is refused.
                let mut c = Replay::new(
                    &ReplayConfig {
                        capacity: 17,
                        ..cfg
                    },
                    3,
                    2,
                );
                assert!(c.restore(&bytes).is_err());
                assert!(
                    b.restore(&bytes[..bytes.len().saturating_sub(1)]).is_err()
                        || n == 0 && bytes.len() < 8
                );
            }
        }
    }
}
