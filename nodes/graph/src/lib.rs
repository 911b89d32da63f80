//! The navigation node set described once, and the two ways to run it.
//!
//! [`nav`] is the graph: the nodes (binary, parameters file, the `-p` overrides of a run)
//! and the topics between them (type, QoS, from → to). [`launch`] starts those nodes as
//! processes, each its own DDS participant (what `executor_eval` does by default);
//! [`inproc`] runs the same nodes in one process on sim time, with each node's parameters
//! read from the very arguments its process would get, and the node cores called in the
//! order the lockstep chain imposes on the processes. Same seed, same outcome either way
//! (`tests/tests/executor_lockstep.rs` checks it goal by goal), the in-process way without
//! DDS and many times faster.

pub mod inproc;
pub mod launch;
pub mod nav;

#[cfg(test)]
mod tests;
