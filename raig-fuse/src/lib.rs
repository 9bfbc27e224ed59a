//! raig-fuse: the product path, what a robot or the Python package embeds. Filters by name
//! (`registry`), preparing and running one on a recording (`prepare`) or on a stream frame by
//! frame (`stream`), an attitude filter on the fused rates and the specific force (`attitude`), the output tables (`columns`) and the fused estimate as ROS 2 Imu messages (`bag`), the run's summary lines (`summary`) and
//! scoring an output against a recording's truth (`score`). It
//! depends only on raig-core, raig-models, raig-filters and raig-io: no CLI, plotting, tuning or
//! experiment code comes with it.

pub mod attitude;
pub mod bag;
pub mod columns;
pub mod prepare;
pub mod registry;
pub mod score;
pub mod stream;
pub mod summary;

pub use attitude::*;
pub use columns::*;
pub use prepare::*;
pub use stream::*;
pub use summary::*;
