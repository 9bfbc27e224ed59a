//! raig-bench: the experiment bench. Holds the `raig` command's building blocks (column flags,
//! the registry of named filters) so the binary, the experiment runner and the benches share
//! them.

pub mod experiment;
pub mod inspect;
pub mod plot;
pub mod protocol;
pub mod registry;
pub mod reproduce;
