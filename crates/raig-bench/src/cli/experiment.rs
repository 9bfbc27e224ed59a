//! `raig experiment FILE.toml -o DIR`: run a declarative experiment (see
//! `raig_bench::experiment`) and write its results, summary, figure and report.

use std::path::PathBuf;

use clap::Args;
use raig_bench::experiment::Experiment;

/// Arguments of `raig experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// The experiment file (TOML).
    pub file: PathBuf,
    /// Output folder: results.csv, summary.csv, summary.json, PNG figures, REPORT.md.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Apply the file's [quick] overrides (fewer hours and runs).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads; 0 for all cores. Results are identical whatever the count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run even when the memory estimate exceeds the 8 GB cap.
    #[arg(long)]
    pub allow_large: bool,
}

pub fn run(args: &ExperimentArgs) -> anyhow::Result<()> {
    raig_filters::link_registered_configs();
    check_threads(args.threads)?;
    let experiment = Experiment::load_with(&args.file, args.quick, &args.output, args.allow_large)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let output = pool.install(|| experiment.run())?;
    for claim in &output.claims {
        eprintln!(
            "{}: {} -> {} ({})",
            if claim.holds {
                "holds"
            } else {
                "DOES NOT HOLD"
            },
            claim.claim,
            claim.raig,
            claim.paper
        );
    }
    eprintln!(
        "{}: {} cases in {:.1} s -> {}",
        output.name,
        output.cases,
        output.wall_s,
        args.output.join("REPORT.md").display()
    );
    Ok(())
}

/// Arguments of `raig reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Folder of the paper's experiment files (static.toml, fig8.toml, fig9.toml); default
    /// `experiments/paper` here, else the repository's copy this raig was built from.
    #[arg(long, value_name = "DIR")]
    pub experiments: Option<PathBuf>,
    /// Output folder for REPORT.md, figures and tables.
    #[arg(long, default_value = "out/reproduce", value_name = "DIR")]
    pub out: PathBuf,
    /// The same pipeline on fewer hours and runs.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads; 0 for all cores. Results are identical whatever the count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// Refuse a worker count no machine has (each thread reserves a stack).
pub fn check_threads(threads: usize) -> anyhow::Result<()> {
    const MAX_THREADS: usize = 1024;
    anyhow::ensure!(
        threads <= MAX_THREADS,
        "--threads: expected at most {MAX_THREADS} worker threads (0 for all cores), found {threads}"
    );
    Ok(())
}

pub fn run_reproduce(args: &ReproduceArgs) -> anyhow::Result<()> {
    raig_filters::link_registered_configs();
    check_threads(args.threads)?;
    let experiments = raig_bench::reproduce::experiments_dir(args.experiments.as_deref())
        .map_err(anyhow::Error::msg)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let sections =
        pool.install(|| raig_bench::reproduce::reproduce(&experiments, &args.out, args.quick))?;
    let claims: Vec<_> = sections.iter().flat_map(|s| s.claims.iter()).collect();
    for s in &sections {
        for c in &s.claims {
            eprintln!(
                "{:<7} {:<13} {} -> {}",
                s.figure,
                if c.holds { "holds" } else { "DOES NOT HOLD" },
                c.claim,
                c.raig
            );
        }
    }
    eprintln!(
        "{} of {} claims hold; report: {}",
        claims.iter().filter(|c| c.holds).count(),
        claims.len(),
        args.out.join("REPORT.md").display()
    );
    Ok(())
}
