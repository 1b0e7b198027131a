//! Checkpoints: the full [`WorldState`] and the run's own bookkeeping (`extra`, opaque bytes),
//! in a little-endian binary file with a magic number, a format version and a CRC-32 of
//! everything before it.
//!
//! Layout (version 2): `EDDY-CHECKPOINT\0`, u32 version, u32 dimension, u64 particle count n,
//! u64 step, f64 time, u64 rebuilds, u8 has-reference, n·D f32 positions, n·D f32 velocities,
//! n u32 ids, [n·D f32 reference positions], u64 solver-state length s, s f32 solver state,
//! [version 4: u8 has-flow, then with it u32 next id, u64 created, u64 removed, u64 emitter
//! count e, e f64 distances travelled], [version 5: u8 has-bodies, then with them u64 engine
//! length, the engine's bytes (rapier's snapshot), u64 boundary count b, b u32 boundary order,
//! u64 body-sample count k, k·D f32 reference positions], u64 extra length, extra bytes, u32
//! CRC-32 (version 3: the same layout without the flow; version 4 without the bodies).
//! Versions 1 (no solver state), 2 (DFSPH's density warm start stored as π Δt_last², converted
//! to π on reading), 3 and 4 are still read.

use crate::bodies::BodiesState;
use crate::emitters::Flow;
use crate::vector::Vector;
use crate::world::WorldState;

const MAGIC: &[u8; 16] = b"EDDY-CHECKPOINT\0";

/// The format version written and read.
pub const VERSION: u32 = 5;

/// A checkpoint that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// Not a checkpoint at all.
    #[error("not an eddy checkpoint (the file does not start with the checkpoint's magic number)")]
    NotACheckpoint,
    /// Written by another format version.
    #[error("checkpoint format version {found}, this eddy reads versions 1 to {VERSION}")]
    Version {
        /// The file's version.
        found: u32,
    },
    /// For the other dimension.
    #[error("the checkpoint is of a {found}D simulation, the scene is {expected}D")]
    Dimension {
        /// The file's dimension.
        found: u32,
        /// The scene's.
        expected: u32,
    },
    /// Cut short or corrupted.
    #[error("the checkpoint is damaged: {0}")]
    Damaged(String),
}

/// Serialises `state` and `extra` into a checkpoint.
pub fn encode<V: Vector>(state: &WorldState<V>, extra: &[u8]) -> Vec<u8> {
    let n = state.position.len();
    let mut out = Vec::with_capacity(64 + n * (4 * 3 * V::DIM + 4) + extra.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(V::DIM as u32).to_le_bytes());
    out.extend_from_slice(&(n as u64).to_le_bytes());
    out.extend_from_slice(&state.step.to_le_bytes());
    out.extend_from_slice(&state.time.to_le_bytes());
    out.extend_from_slice(&state.rebuilds.to_le_bytes());
    out.push(u8::from(state.reference.is_some()));
    let vectors = |out: &mut Vec<u8>, values: &[V]| {
        for v in values {
            for a in 0..V::DIM {
                out.extend_from_slice(&v.get(a).to_le_bytes());
            }
        }
    };
    vectors(&mut out, &state.position);
    vectors(&mut out, &state.velocity);
    for id in &state.id {
        out.extend_from_slice(&id.to_le_bytes());
    }
    if let Some(reference) = &state.reference {
        vectors(&mut out, reference);
    }
    out.extend_from_slice(&(state.solver_state.len() as u64).to_le_bytes());
    for x in &state.solver_state {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.push(u8::from(state.flow.is_some()));
    if let Some(flow) = &state.flow {
        out.extend_from_slice(&flow.next_id.to_le_bytes());
        out.extend_from_slice(&flow.created.to_le_bytes());
        out.extend_from_slice(&flow.removed.to_le_bytes());
        out.extend_from_slice(&(flow.travelled.len() as u64).to_le_bytes());
        for t in &flow.travelled {
            out.extend_from_slice(&t.to_le_bytes());
        }
    }
    out.push(u8::from(state.bodies.is_some()));
    if let Some(bodies) = &state.bodies {
        out.extend_from_slice(&(bodies.engine.len() as u64).to_le_bytes());
        out.extend_from_slice(&bodies.engine);
        out.extend_from_slice(&(bodies.boundary_order.len() as u64).to_le_bytes());
        for k in &bodies.boundary_order {
            out.extend_from_slice(&k.to_le_bytes());
        }
        out.extend_from_slice(&(bodies.reference.len() as u64).to_le_bytes());
        vectors(&mut out, &bodies.reference);
    }
    out.extend_from_slice(&(extra.len() as u64).to_le_bytes());
    out.extend_from_slice(extra);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CheckpointError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| CheckpointError::Damaged(format!("cut short at byte {}", self.bytes.len())))?;
        let slice = &self.bytes[self.at..end];
        self.at = end;
        Ok(slice)
    }
    fn u32(&mut self) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn f32(&mut self) -> Result<f32, CheckpointError> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    fn vectors<V: Vector>(&mut self, n: usize) -> Result<Vec<V>, CheckpointError> {
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let mut v = V::ZERO;
            for a in 0..V::DIM {
                v.set(a, self.f32()?);
            }
            out.push(v);
        }
        Ok(out)
    }
}

/// Reads a checkpoint: the state and the extra bytes.
pub fn decode<V: Vector>(bytes: &[u8]) -> Result<(WorldState<V>, Vec<u8>), CheckpointError> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::NotACheckpoint);
    }
    let mut r = Reader { bytes, at: MAGIC.len() };
    let version = r.u32()?;
    if !(1..=VERSION).contains(&version) {
        return Err(CheckpointError::Version { found: version });
    }
    if bytes.len() < 4 {
        return Err(CheckpointError::Damaged("too short".into()));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != stored {
        return Err(CheckpointError::Damaged("the checksum does not match (the file was cut short or altered)".into()));
    }
    let dimension = r.u32()?;
    if dimension != V::DIM as u32 {
        return Err(CheckpointError::Dimension { found: dimension, expected: V::DIM as u32 });
    }
    let n = r.u64()? as usize;
    if n > body.len() {
        return Err(CheckpointError::Damaged(format!("{n} particles cannot fit in {} bytes", body.len())));
    }
    let step = r.u64()?;
    let time = f64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes"));
    let rebuilds = r.u64()?;
    let has_reference = r.take(1)?[0] != 0;
    let position = r.vectors(n)?;
    let velocity = r.vectors(n)?;
    let mut id = Vec::with_capacity(n);
    for _ in 0..n {
        id.push(r.u32()?);
    }
    let reference = if has_reference { Some(r.vectors(n)?) } else { None };
    let mut solver_state = Vec::new();
    if version >= 2 {
        let s = r.u64()? as usize;
        if s > body.len() {
            return Err(CheckpointError::Damaged(format!("{s} solver values cannot fit in {} bytes", body.len())));
        }
        for _ in 0..s {
            solver_state.push(r.f32()?);
        }
    }
    // Version 2's DFSPH state, [Δt_last, step cap, (π Δt_last², π^v Δt) per particle, the
    // continuity densities if any]: the density solver's warm start is now π itself.
    if version == 2 && (solver_state.len() == 2 + 2 * n || solver_state.len() == 2 + 3 * n) {
        let last = solver_state[0];
        if last > 0.0 {
            for k in 0..n {
                solver_state[2 + 2 * k] /= last * last;
            }
        }
    }
    let mut flow = None;
    if version >= 4 && r.take(1)?[0] != 0 {
        let next_id = r.u32()?;
        let created = r.u64()?;
        let removed = r.u64()?;
        let e = r.u64()? as usize;
        if e > body.len() {
            return Err(CheckpointError::Damaged(format!("{e} emitters cannot fit in {} bytes", body.len())));
        }
        let mut travelled = Vec::with_capacity(e);
        for _ in 0..e {
            travelled.push(f64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes")));
        }
        flow = Some(Flow { next_id, created, removed, travelled });
    }
    let mut bodies = None;
    if version >= 5 && r.take(1)?[0] != 0 {
        let engine = r.u64()? as usize;
        let engine = r.take(engine)?.to_vec();
        let b = r.u64()? as usize;
        if b > body.len() {
            return Err(CheckpointError::Damaged(format!("{b} boundary particles cannot fit in {} bytes", body.len())));
        }
        let mut boundary_order = Vec::with_capacity(b);
        for _ in 0..b {
            boundary_order.push(r.u32()?);
        }
        let k = r.u64()? as usize;
        if k > body.len() {
            return Err(CheckpointError::Damaged(format!("{k} body particles cannot fit in {} bytes", body.len())));
        }
        let reference = r.vectors(k)?;
        bodies = Some(BodiesState { engine, boundary_order, reference });
    }
    let extra_len = r.u64()? as usize;
    let extra = r.take(extra_len)?.to_vec();
    if r.at != body.len() {
        return Err(CheckpointError::Damaged(format!("{} bytes left over", body.len() - r.at)));
    }
    Ok((WorldState { step, time, rebuilds, position, velocity, id, reference, solver_state, flow, bodies }, extra))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    fn state() -> WorldState<Vec2> {
        WorldState {
            step: 7,
            time: 0.125,
            rebuilds: 3,
            position: vec![Vec2::new(1.0, 2.0), Vec2::new(3.0, 4.0)],
            velocity: vec![Vec2::new(-1.0, 0.5), Vec2::ZERO],
            id: vec![1, 0],
            reference: Some(vec![Vec2::new(1.0, 2.5), Vec2::new(3.0, 4.5)]),
            solver_state: vec![0.01, 1.0, 2.0, -3.0, 4.0],
            flow: None,
            bodies: None,
        }
    }

    /// `bytes` of the current version, whose extra is `extra` bytes long, rewritten as version
    /// `version` (3 or 4): without the flags of the later layouts (the flow's from version 4,
    /// the bodies' from 5, both 0), which sit before the extra's length.
    fn as_version(bytes: &[u8], extra: usize, version: u32) -> Vec<u8> {
        let flags = (VERSION - version) as usize;
        let end = bytes.len() - 4 - extra - 8;
        assert!(bytes[end - flags..end].iter().all(|&b| b == 0));
        let mut old: Vec<u8> = [&bytes[..end - flags], &bytes[end..bytes.len() - 4]].concat();
        old[16..20].copy_from_slice(&version.to_le_bytes());
        let crc = crc32fast::hash(&old);
        old.extend_from_slice(&crc.to_le_bytes());
        old
    }

    #[test]
    fn the_flow_round_trips_and_version_3_and_4_files_are_read() {
        let mut with_flow = state();
        with_flow.flow = Some(Flow { next_id: 9, created: 7, removed: 3, travelled: vec![0.25, f64::NAN] });
        let (back, extra) = decode::<Vec2>(&encode(&with_flow, b"x")).unwrap();
        let flow = back.flow.clone().unwrap();
        assert_eq!((flow.next_id, flow.created, flow.removed, flow.travelled[0]), (9, 7, 3, 0.25));
        assert!(flow.travelled[1].is_nan() && extra == b"x");
        for version in [3, 4] {
            let old = as_version(&encode(&state(), b"extra"), 5, version);
            assert_eq!(decode::<Vec2>(&old).unwrap(), (state(), b"extra".to_vec()), "version {version}");
        }
    }

    #[test]
    fn the_bodies_round_trip() {
        let mut with_bodies = state();
        with_bodies.bodies = Some(BodiesState {
            engine: vec![1, 2, 3, 250],
            boundary_order: vec![2, 0, 1],
            reference: vec![Vec2::new(0.5, -0.25)],
        });
        let bytes = encode(&with_bodies, b"x");
        assert_eq!(decode::<Vec2>(&bytes).unwrap(), (with_bodies, b"x".to_vec()));
        assert!(matches!(decode::<Vec2>(&bytes[..bytes.len() - 12]), Err(CheckpointError::Damaged(_))));
    }

    #[test]
    fn version_1_files_are_still_read() {
        let mut old_state = state();
        old_state.solver_state.clear();
        let bytes = as_version(&encode(&old_state, b"extra"), 5, 3);
        // Version 1 had no solver state: drop its (zero) length and the CRC, set version 1.
        let at = 16 + 4 + 4 + 8 + 8 + 8 + 8 + 1 + 2 * (2 * 2 * 4) + 2 * 4 + 2 * 2 * 4;
        assert_eq!(&bytes[at..at + 8], &0u64.to_le_bytes());
        let mut v1: Vec<u8> = [&bytes[..at], &bytes[at + 8..bytes.len() - 4]].concat();
        v1[16..20].copy_from_slice(&1u32.to_le_bytes());
        let crc = crc32fast::hash(&v1);
        v1.extend_from_slice(&crc.to_le_bytes());
        let (back, extra) = decode::<Vec2>(&v1).unwrap();
        assert_eq!((back, extra), (old_state, b"extra".to_vec()));
    }

    #[test]
    fn version_2_warm_starts_are_converted() {
        // Two particles: [Δt_last, step cap, (π Δt², π^v Δt) × 2].
        let mut old_state = state();
        old_state.solver_state = vec![0.01, 0.005, 2e-4, 3.0, -1e-4, 4.0];
        let mut v2 = as_version(&encode(&old_state, b""), 0, 3);
        v2.truncate(v2.len() - 4);
        v2[16..20].copy_from_slice(&2u32.to_le_bytes());
        let crc = crc32fast::hash(&v2);
        v2.extend_from_slice(&crc.to_le_bytes());
        let (back, _) = decode::<Vec2>(&v2).unwrap();
        let expected = [0.01, 0.005, 2.0, 3.0, -1.0, 4.0];
        for (got, want) in back.solver_state.iter().zip(expected) {
            assert!((got - want).abs() <= 1e-5 * want.abs().max(1.0), "{:?}", back.solver_state);
        }
        // Version 3 keeps the values as they are.
        assert_eq!(decode::<Vec2>(&encode(&old_state, b"")).unwrap().0, old_state);
    }

    #[test]
    fn round_trip() {
        let bytes = encode(&state(), b"extra");
        let (back, extra) = decode::<Vec2>(&bytes).unwrap();
        assert_eq!(back, state());
        assert_eq!(extra, b"extra");
    }

    #[test]
    fn damage_is_detected() {
        let mut bytes = encode(&state(), b"");
        bytes[40] ^= 1;
        assert!(matches!(decode::<Vec2>(&bytes), Err(CheckpointError::Damaged(_))));
        let bytes = encode(&state(), b"");
        assert!(matches!(decode::<Vec2>(&bytes[..bytes.len() - 9]), Err(CheckpointError::Damaged(_))));
        assert!(matches!(decode::<glam::Vec3A>(&bytes), Err(CheckpointError::Dimension { .. })));
        assert_eq!(decode::<Vec2>(b"hello"), Err(CheckpointError::NotACheckpoint));
    }
}
