//! eddy's benchmark harness, shared by `eddy bench` and the `eddy-bench` comparisons: the timed
//! dam-break cases and their `RESULT` lines in the peer harnesses' format ([`harness`]), and the
//! surface reconstruction's timing ([`surface`]).

pub mod harness;
pub mod surface;

pub use harness::{machine, measure, measure_split, BenchError, Case, Measured, RankShare, STANDARD};
