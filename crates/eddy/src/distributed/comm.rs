//! The collective operations a domain-decomposed run needs, behind one trait: MPI's (the CLI's
//! `mpi` feature implements it on rsmpi) or a group of threads in one process
//! ([`ThreadComm`], which the tests and a single machine can use without MPI).
//!
//! Everything travels as 32-bit words (f32 as its bits, u64 as two words): the particle
//! records of [`super::records`] and the counts of the partition.

use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// A collective operation that could not complete: another rank failed or left.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("rank {rank} of {size}: {what}")]
pub struct CommError {
    /// This rank.
    pub rank: usize,
    /// The ranks in the run.
    pub size: usize,
    /// What went wrong.
    pub what: String,
}

/// The ranks of one run and the collectives between them. Every rank calls each collective in
/// the same order (as MPI requires).
pub trait Communicator {
    /// This rank, 0 to size − 1.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Sends `send[d]` to rank d (one buffer per rank, this rank's own included) and returns
    /// what each rank sent to this one, indexed by sender.
    fn all_to_all(&mut self, send: Vec<Vec<u32>>) -> Result<Vec<Vec<u32>>, CommError>;
    /// Sends each `(rank, words)` of `send` to its rank and returns what each rank of `from`
    /// sent this one, in `from`'s order: an exchange between neighbours only, with no message
    /// to or from the other ranks (MPI: non-blocking sends, then the receives). Every rank calls
    /// it together; a rank in one's `send` has that one in its `from`. By default, an
    /// [`Communicator::all_to_all`] with empty buffers for the others.
    fn exchange(&mut self, send: Vec<(usize, Vec<u32>)>, from: &[usize]) -> Result<Vec<Vec<u32>>, CommError> {
        let mut buffers = vec![Vec::new(); self.size()];
        for (r, words) in send {
            if r >= buffers.len() {
                return Err(self.error(format!("a message to rank {r} of {}", buffers.len())));
            }
            buffers[r] = words;
        }
        let mut received = self.all_to_all(buffers)?;
        Ok(from.iter().map(|&r| std::mem::take(&mut received[r])).collect())
    }
    /// Every rank's `mine`, indexed by rank.
    fn all_gather(&mut self, mine: &[u32]) -> Result<Vec<Vec<u32>>, CommError>;
    /// Element-wise sums over the ranks of `values` (the same length on every rank), in place.
    fn all_sum(&mut self, values: &mut [u32]) -> Result<(), CommError> {
        let all = self.all_gather(values)?;
        for v in values.iter_mut() {
            *v = 0;
        }
        for other in &all {
            if other.len() != values.len() {
                return Err(self.error(format!(
                    "a sum over the ranks got {} values from one rank and {} here",
                    other.len(),
                    values.len()
                )));
            }
            for (v, &o) in values.iter_mut().zip(other) {
                *v = v.wrapping_add(o);
            }
        }
        Ok(())
    }
    /// An error of this rank.
    fn error(&self, what: String) -> CommError {
        CommError { rank: self.rank(), size: self.size(), what }
    }
}

/// The largest of every rank's `x` (NaN if any rank's is NaN).
pub fn max_f32(comm: &mut dyn Communicator, x: f32) -> Result<f32, CommError> {
    let all = comm.all_gather(&[x.to_bits()])?;
    let mut out = f32::NEG_INFINITY;
    for v in all {
        let y = f32::from_bits(v[0]);
        if y.is_nan() {
            return Ok(f32::NAN);
        }
        out = out.max(y);
    }
    Ok(out)
}

/// Every rank's u64 `x`, indexed by rank.
pub fn gather_u64(comm: &mut dyn Communicator, x: u64) -> Result<Vec<u64>, CommError> {
    Ok(comm.all_gather(&split_u64(x))?.into_iter().map(|w| join_u64(w[0], w[1])).collect())
}

/// Whether any rank's `x` is true.
pub fn any(comm: &mut dyn Communicator, x: bool) -> Result<bool, CommError> {
    Ok(comm.all_gather(&[u32::from(x)])?.iter().any(|w| w[0] != 0))
}

/// A u64 as two words, low first.
#[inline(always)]
pub fn split_u64(x: u64) -> [u32; 2] {
    [x as u32, (x >> 32) as u32]
}

/// Two words, low first, as a u64.
#[inline(always)]
pub fn join_u64(lo: u32, hi: u32) -> u64 {
    lo as u64 | (hi as u64) << 32
}

/// One rank of a group of threads in this process that stand for the ranks of a run: the
/// collectives meet at a barrier. A rank dropped before the others (a panic, an early return)
/// fails their next collective with a [`CommError`] instead of leaving them waiting.
#[derive(Debug)]
pub struct ThreadComm {
    rank: usize,
    size: usize,
    shared: Arc<Shared>,
}

#[derive(Debug)]
struct Shared {
    state: Mutex<Meeting>,
    turn: Condvar,
}

#[derive(Debug)]
struct Meeting {
    /// `slots[from][to]`: the buffers in transit.
    slots: Vec<Vec<Vec<u32>>>,
    /// Ranks arrived at the current barrier.
    arrived: usize,
    /// Barriers completed.
    generation: u64,
    /// A rank left: every later collective fails.
    left: Option<usize>,
}

impl ThreadComm {
    /// The `size` ranks of a new group (give each to its own thread).
    pub fn group(size: usize) -> Vec<ThreadComm> {
        assert!(size > 0, "a group needs at least one rank");
        let shared = Arc::new(Shared {
            state: Mutex::new(Meeting {
                slots: vec![vec![Vec::new(); size]; size],
                arrived: 0,
                generation: 0,
                left: None,
            }),
            turn: Condvar::new(),
        });
        (0..size).map(|rank| ThreadComm { rank, size, shared: shared.clone() }).collect()
    }

    /// Deposits this rank's part (`deposit`), waits for every rank, takes its share
    /// (`collect`) and waits again, so that no rank deposits the next collective's part before
    /// all have collected this one's.
    fn meet<T>(
        &mut self,
        deposit: impl FnOnce(&mut Meeting),
        collect: impl FnOnce(&mut Meeting) -> T,
    ) -> Result<T, CommError> {
        let mut m = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        deposit(&mut m);
        let mut m = self.barrier(m)?;
        let out = collect(&mut m);
        drop(self.barrier(m)?);
        Ok(out)
    }

    fn barrier<'a>(&self, mut m: MutexGuard<'a, Meeting>) -> Result<MutexGuard<'a, Meeting>, CommError> {
        if let Some(r) = m.left {
            return Err(self.error(format!("rank {r} left the run")));
        }
        let generation = m.generation;
        m.arrived += 1;
        if m.arrived == self.size {
            m.arrived = 0;
            m.generation += 1;
            self.shared.turn.notify_all();
            return Ok(m);
        }
        while m.generation == generation {
            if let Some(r) = m.left {
                return Err(self.error(format!("rank {r} left the run")));
            }
            m = self.shared.turn.wait(m).unwrap_or_else(|e| e.into_inner());
        }
        Ok(m)
    }
}

impl Drop for ThreadComm {
    fn drop(&mut self) {
        let mut m = self.shared.state.lock().unwrap_or_else(|e| e.into_inner());
        if m.left.is_none() {
            m.left = Some(self.rank);
        }
        self.shared.turn.notify_all();
    }
}

impl Communicator for ThreadComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_to_all(&mut self, send: Vec<Vec<u32>>) -> Result<Vec<Vec<u32>>, CommError> {
        if send.len() != self.size {
            return Err(self.error(format!("all_to_all needs {} buffers, got {}", self.size, send.len())));
        }
        let (rank, size) = (self.rank, self.size);
        self.meet(
            |m| m.slots[rank] = send,
            |m| (0..size).map(|from| std::mem::take(&mut m.slots[from][rank])).collect(),
        )
    }

    fn all_gather(&mut self, mine: &[u32]) -> Result<Vec<Vec<u32>>, CommError> {
        let size = self.size;
        self.all_to_all(vec![mine.to_vec(); size])
    }
}
