//! `raig experiment FILE.toml -o DIR`: run a declarative experiment (see
//! `raig_bench::experiment`) and write its results, summary, figure and report.

use std::path::PathBuf;

use anyhow::Context;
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
            claim.verdict_text(),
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
    if experiment.file.sweep.is_some() {
        let output = pool.install(|| experiment.run_sweep())?;
        eprintln!(
            "{}: {} sweep points in {:.1} s -> {}",
            output.name,
            experiment.sweep_points().len(),
            output.wall_s,
            out.join("REPORT.md").display()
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
    /// Afterwards, replace the claims table of this Markdown file (between the
    /// `<!-- reproduce:claims -->` markers) with the report's: how the README's table is made.
    #[arg(long, value_name = "FILE", conflicts_with = "quick")]
    pub update_readme: Option<PathBuf>,
}

/// Arguments of `raig identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Folder of the paper's experiment files (static.toml, fig8.toml, fig9.toml); default
    /// `experiments/paper` here, else the repository's copy this raig was built from.
    #[arg(long, value_name = "DIR")]
    pub experiments: Option<PathBuf>,
    /// Output folder for IDENTIFY.md, identify.json and the figures.
    #[arg(long, default_value = "out/identify", value_name = "DIR")]
    pub out: PathBuf,
    /// The files' [quick] settings (fewer hours and runs): a target fails only when its
    /// interval lies outside the paper's range; an inconclusive one passes.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads; 0 for all cores. Results are identical whatever the count.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// `raig identify`: print every sensor target beside the paper's value and fail (non-zero
/// exit) when one does not hold (with `--quick`, when one fails).
pub fn run_identify(args: &IdentifyArgs) -> anyhow::Result<()> {
    let sections = on_paper_files(args.experiments.as_deref(), args.threads, |dir| {
        raig_bench::reproduce::identify(dir, &args.out, args.quick)
    })?;
    let mut off = Vec::new();
    for s in &sections {
        for c in &s.claims {
            println!(
                "{:<7} {:<13} {}\n        paper: {}\n        raig:  {}",
                s.figure,
                c.verdict_text(),
                c.claim,
                c.paper,
                c.raig
            );
            let bad = match c.verdict {
                raig_bench::experiment::Verdict::Holds => false,
                raig_bench::experiment::Verdict::Fails => true,
                raig_bench::experiment::Verdict::Inconclusive => !args.quick,
            };
            if bad {
                off.push(format!("{} {}", s.figure, c.claim));
            }
        }
    }
    let claims: Vec<_> = sections.iter().flat_map(|s| s.claims.iter()).collect();
    eprintln!(
        "{}; report: {}",
        raig_bench::reproduce::verdict_counts(claims.iter().copied()),
        args.out.join("IDENTIFY.md").display()
    );
    anyhow::ensure!(
        off.is_empty(),
        "{} sensor target(s) out of tolerance{}: {}",
        off.len(),
        if args.quick {
            " (failing)"
        } else {
            " (failing or undecided)"
        },
        off.join("; ")
    );
    Ok(())
}

/// Run `work` on the paper's experiment folder (`given`, or the one
/// [`raig_bench::reproduce::experiments_dir`] finds) in a pool of `threads` workers (0: all
/// cores): `raig reproduce` and `raig identify`.
fn on_paper_files<T: Send>(
    given: Option<&std::path::Path>,
    threads: usize,
    work: impl FnOnce(&std::path::Path) -> Result<T, raig_bench::experiment::ExperimentError> + Send,
) -> anyhow::Result<T> {
    raig_filters::link_registered_configs();
    check_threads(threads)?;
    let experiments = raig_bench::reproduce::experiments_dir(given).map_err(anyhow::Error::msg)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    Ok(pool.install(|| work(&experiments))?)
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
    // The file must take the table before the run, not after ten minutes of work.
    let readme = match &args.update_readme {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("--update-readme: cannot read {}", path.display()))?;
            raig_bench::reproduce::replace_claims_block(&text, "")
                .map_err(|e| anyhow::anyhow!("--update-readme: {}: {e}", path.display()))?;
            Some((path, text))
        }
        None => None,
    };
    let sections = on_paper_files(args.experiments.as_deref(), args.threads, |dir| {
        raig_bench::reproduce::reproduce(dir, &args.out, args.quick)
    })?;
    let claims: Vec<_> = sections.iter().flat_map(|s| s.claims.iter()).collect();
    for s in &sections {
        for c in &s.claims {
            eprintln!(
                "{:<7} {:<13} {} -> {}",
                s.figure,
                c.verdict_text(),
                c.claim,
                c.raig
            );
        }
    }
    eprintln!(
        "{}; report: {}",
        raig_bench::reproduce::verdict_counts(claims.iter().copied()),
        args.out.join("REPORT.md").display()
    );
    if let Some((path, text)) = readme {
        let report_path = args.out.join("REPORT.md");
        let report = std::fs::read_to_string(&report_path)
            .with_context(|| format!("cannot read {}", report_path.display()))?;
        let block = raig_bench::reproduce::claims_block(&report).ok_or_else(|| {
            anyhow::anyhow!(
                "{}: no claims table between its markers",
                report_path.display()
            )
        })?;
        let updated = raig_bench::reproduce::replace_claims_block(&text, block)
            .map_err(|e| anyhow::anyhow!("--update-readme: {}: {e}", path.display()))?;
        raig_io::write_atomic(path, updated.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("claims table of {} updated", path.display());
    }
    Ok(())
}
