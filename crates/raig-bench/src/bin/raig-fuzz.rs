//! `raig-fuzz`: run the fuzz harness (`raig_bench::fuzz`) for a given time; `cargo xtask fuzz
//! --minutes N` calls it. Exits non-zero when any input panicked or a filter emitted a
//! non-finite rate.

use std::time::Duration;

use anyhow::Context;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut seconds = 60.0f64;
    let mut seed = 1u64;
    let mut replay = None;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--seconds" => {
                seconds = args
                    .next()
                    .context("--seconds needs a value")?
                    .parse()
                    .context("--seconds: expected a number of seconds")?
            }
            "--seed" => {
                seed = args
                    .next()
                    .context("--seed needs a value")?
                    .parse()
                    .context("--seed: expected an unsigned integer")?
            }
            "--replay" => {
                replay = Some(
                    args.next()
                        .context("--replay needs a case number")?
                        .parse::<u64>()
                        .context("--replay: expected a case number")?,
                )
            }
            other => anyhow::bail!(
                "unknown argument `{other}` (expected --seconds S, --seed N, --replay CASE)"
            ),
        }
    }
    anyhow::ensure!(
        seconds.is_finite() && seconds > 0.0,
        "--seconds: expected a positive number, found {seconds}"
    );
    let report = match replay {
        Some(case) => {
            eprintln!("replaying case {case} of seed {seed} ...");
            raig_bench::fuzz::replay(seed, case)
        }
        None => {
            eprintln!("fuzzing for {seconds} s from seed {seed} ...");
            raig_bench::fuzz::run(Duration::from_secs_f64(seconds), seed)
        }
    };
    println!(
        "{} inputs (csv {}, filter-toml {}, sim-toml {}, frames {}, array-toml {}); {} failures",
        report.total(),
        report.cases[0],
        report.cases[1],
        report.cases[2],
        report.cases[3],
        report.cases[4],
        report.failures.len()
    );
    for f in &report.failures {
        println!("  {f}");
    }
    anyhow::ensure!(
        report.failures.is_empty(),
        "the fuzz harness found failures"
    );
    Ok(())
}
