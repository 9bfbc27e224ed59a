//! `raig experiment FILE.toml -o DIR`: run a declarative experiment (see
//! `raig_bench::experiment`) and write its results, summary, figure and report.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use raig_bench::experiment::{Experiment, ExperimentOutput, Shard};

/// Arguments of `raig experiment`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub command: Option<ExperimentCommand>,
    /// The experiment file (TOML).
    #[arg(required = true)]
    pub file: Option<PathBuf>,
    /// Output folder: results.csv, summary.csv, summary.json, PNG figures, REPORT.md.
    #[arg(short, long, value_name = "DIR", required = true)]
    pub output: Option<PathBuf>,
    /// Apply the file's [quick] overrides (fewer hours and runs).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads; 0 for all cores. Results are identical whatever the count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run even when the memory estimate exceeds the 8 GB cap.
    #[arg(long)]
    pub allow_large: bool,
    /// Run only the K-th of N deterministic slices of the (n, run) cases (1 <= K <= N), e.g.
    /// one task of a Slurm array job; the folder then holds that shard's results.csv and
    /// shard.json, for `raig experiment merge`.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
}

/// `raig experiment merge`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// Merge the folders of `raig experiment --shard K/N` (every shard of one experiment, each
    /// once) into the results, summary, figure and report an unsharded run writes.
    Merge {
        /// The shards' output folders.
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Output folder of the merged run.
        #[arg(short, long, value_name = "DIR")]
        output: PathBuf,
    },
}

fn parse_shard(text: &str) -> Result<Shard, String> {
    text.parse()
}

fn print_claims(output: &ExperimentOutput, report: &std::path::Path) {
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
        report.display()
    );
}

pub fn run(args: &ExperimentArgs) -> anyhow::Result<()> {
    raig_filters::link_registered_configs();
    if let Some(ExperimentCommand::Merge { dirs, output }) = &args.command {
        let merged = raig_bench::experiment::merge(dirs, output)?;
        print_claims(&merged, &output.join("REPORT.md"));
        return Ok(());
    }
    let (Some(file), Some(out)) = (&args.file, &args.output) else {
        anyhow::bail!("raig experiment: expected FILE.toml and -o DIR (or `merge DIR... -o DIR`)");
    };
    check_threads(args.threads)?;
    let experiment = Experiment::load_with(file, args.quick, out, args.allow_large)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    if let Some(shard) = args.shard {
        let started = std::time::Instant::now();
        let rows = pool.install(|| experiment.run_shard(shard))?;
        eprintln!(
            "{}: shard {shard}: {rows} cases in {:.1} s -> {} (merge the shards with `raig experiment merge DIR... -o DIR`)",
            experiment.file.name,
            started.elapsed().as_secs_f64(),
            out.join("results.csv").display()
        );
        return Ok(());
    }
    let output = pool.install(|| experiment.run())?;
    print_claims(&output, &out.join("REPORT.md"));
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
