//! Declarative experiments: a TOML file names the data (a simulator preset or a recording),
//! the protocol (period, runs, gyro counts, segments, calibration, seed), motion models to learn
//! first, the filters to compare (label + full filter config) and the claims to check; the
//! runner executes every (n, run, filter) case in parallel (or one shard of them) and writes
//! `results.csv`, `summary.csv`, `summary.json`, a PNG and `REPORT.md`.
//!
//! Everything that can be checked is checked before any work starts: unknown keys, missing
//! files, filters that do not build for a gyro count, runs that do not fit in the data.
//! Modules as stages, each importing only earlier ones: [`schema`] (the file), [`load`]
//! (parse and check, a sweep's points included), [`runner`] (the cases), [`results`] (the
//! rows), [`stats`] (statistics and claims), [`report`] (the files), [`shard`] (slices and
//! their merge) and [`sweep`] (a `[sweep]` of simulator keys: the experiment once per point,
//! reductions with intervals per point); [`error`] and [`output`] are leaves every stage uses.

mod checks;
pub mod error;
pub mod load;
pub mod output;
pub mod report;
pub mod results;
pub mod runner;
pub mod schema;
pub mod shard;
pub mod stats;
pub mod sweep;

pub use error::ExperimentError;
pub use load::{Experiment, TuneCache};
pub use output::ExperimentOutput;
pub use results::{ResultRow, read_results};
pub use schema::{
    Claim, DataSource, ExperimentFile, FilterEntry, LearnSpec, ProtocolSpec, QuickSpec,
};
pub use shard::{Shard, ShardManifest, merge};
pub use stats::{
    ClaimResult, Interval, SummaryRow, Verdict, mean_and_standard_error, paired_ratio,
};
pub use sweep::{SweepOutput, SweepRow};
