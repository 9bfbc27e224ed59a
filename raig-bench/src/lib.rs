//! raig-bench: the lab. Declarative experiments and their shards (`experiment`), the paper's
//! evaluation protocol (`protocol`), claims on named quantities (`claims`), the reproduction and
//! the sensor identification (`reproduce`), parameter tuning (`tune`) and plots (`plot`). The
//! product path it runs filters through is raig-fuse; the `raig` command is raig-cli.

pub mod claims;
pub mod experiment;
pub mod plot;
pub mod protocol;
pub mod reproduce;
pub mod tune;
