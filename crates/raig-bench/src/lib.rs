//! raig-bench: the experiment bench. Holds the `raig` command's building blocks (the registry
//! of named filters, the fusing pipeline, the evaluation protocol, declarative experiments and
//! their shards, claims on named quantities, the reproduction, parameter tuning, plots, rerun
//! inspection, the fuzz harness) so the binary, the Python package, the experiment runner and the benches
//! share them.

pub mod claims;
pub mod experiment;
pub mod fuse;
pub mod fuzz;
pub mod inspect;
pub mod plot;
pub mod protocol;
pub mod registry;
pub mod reproduce;
pub mod tune;
