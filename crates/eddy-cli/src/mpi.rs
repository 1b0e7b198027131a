//! The ranks of `mpirun` as eddy's [`Communicator`] (the `mpi` feature, on rsmpi and the
//! system's MPI library).

use eddy::distributed::{CommError, Communicator};
use mpi::collective::CommunicatorCollectives;
use mpi::datatype::{Partition, PartitionMut};
use mpi::point_to_point::{Destination, Source};
use mpi::topology::{Communicator as _, SimpleCommunicator};

/// MPI's world communicator.
pub struct Mpi {
    world: SimpleCommunicator,
}

impl Mpi {
    /// The world of the running MPI job: `None` outside `mpirun` or in a world of one rank.
    pub fn world() -> Option<Self> {
        if !mpi::environment::is_initialized() {
            return None;
        }
        let world = SimpleCommunicator::world();
        (world.size() > 1).then_some(Self { world })
    }
}

// SAFETY: MPI is initialised with MPI_THREAD_SERIALIZED (`main`), which allows calls from any
// thread as long as no two overlap; the run's rank loop makes every call from the one thread
// it runs on, and the communicator is moved there, never shared.
unsafe impl Send for Mpi {}

/// Exclusive prefix sums of `counts`: where each rank's part starts.
fn displacements(counts: &[i32]) -> Vec<i32> {
    counts.iter().scan(0, |at, &c| Some(std::mem::replace(at, *at + c))).collect()
}

/// `flat` cut into parts of `counts`.
fn split(flat: Vec<u32>, counts: &[i32]) -> Vec<Vec<u32>> {
    let mut out = Vec::with_capacity(counts.len());
    let mut at = 0;
    for &c in counts {
        out.push(flat[at..at + c as usize].to_vec());
        at += c as usize;
    }
    out
}

impl Communicator for Mpi {
    fn rank(&self) -> usize {
        mpi::topology::Communicator::rank(&self.world) as usize
    }

    fn size(&self) -> usize {
        mpi::topology::Communicator::size(&self.world) as usize
    }

    fn all_to_all(&mut self, send: Vec<Vec<u32>>) -> Result<Vec<Vec<u32>>, CommError> {
        if send.len() != self.size() {
            return Err(self.error(format!("all_to_all needs {} buffers, got {}", self.size(), send.len())));
        }
        let counts: Vec<i32> = send.iter().map(|b| b.len() as i32).collect();
        let mut recv_counts = vec![0i32; counts.len()];
        self.world.all_to_all_into(&counts[..], &mut recv_counts[..]);
        let flat: Vec<u32> = send.concat();
        let mut recv = vec![0u32; recv_counts.iter().map(|&c| c as usize).sum()];
        {
            let send_part = Partition::new(&flat[..], &counts[..], displacements(&counts));
            let displs = displacements(&recv_counts);
            let mut recv_part = PartitionMut::new(&mut recv[..], &recv_counts[..], displs);
            self.world.all_to_all_varcount_into(&send_part, &mut recv_part);
        }
        Ok(split(recv, &recv_counts))
    }

    /// Non-blocking sends to the neighbours, then a receive from each source in turn (each
    /// probed for its length), then the sends completed. Between two ranks the messages keep
    /// their order (MPI's non-overtaking rule), so successive exchanges cannot mix.
    fn exchange(&mut self, send: Vec<(usize, Vec<u32>)>, from: &[usize]) -> Result<Vec<Vec<u32>>, CommError> {
        let size = self.size();
        if let Some(r) = send.iter().map(|(r, _)| *r).chain(from.iter().copied()).find(|&r| r >= size) {
            return Err(self.error(format!("a message to or from rank {r} of {size}")));
        }
        let world = &self.world;
        let received = mpi::request::scope(|scope| {
            let requests: Vec<_> = send
                .iter()
                .map(|(r, words)| world.process_at_rank(*r as i32).immediate_send(scope, &words[..]))
                .collect();
            let received: Vec<Vec<u32>> =
                from.iter().map(|&r| world.process_at_rank(r as i32).receive_vec::<u32>().0).collect();
            for request in requests {
                request.wait();
            }
            received
        });
        Ok(received)
    }

    fn all_gather(&mut self, mine: &[u32]) -> Result<Vec<Vec<u32>>, CommError> {
        let mut counts = vec![0i32; self.size()];
        self.world.all_gather_into(&(mine.len() as i32), &mut counts[..]);
        let mut recv = vec![0u32; counts.iter().map(|&c| c as usize).sum()];
        {
            let displs = displacements(&counts);
            let mut recv_part = PartitionMut::new(&mut recv[..], &counts[..], displs);
            self.world.all_gather_varcount_into(mine, &mut recv_part);
        }
        Ok(split(recv, &counts))
    }

    fn all_sum(&mut self, values: &mut [u32]) -> Result<(), CommError> {
        let send = values.to_vec();
        self.world.all_reduce_into(&send[..], values, mpi::collective::SystemOperation::sum());
        Ok(())
    }
}
