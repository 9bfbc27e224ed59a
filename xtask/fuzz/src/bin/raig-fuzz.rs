//! `raig-fuzz`: run the fuzz harness (`raig_fuzz`) for a given time; `cargo xtask fuzz
//! --minutes N` calls it. Exits non-zero when any input panicked or a filter emitted a
//! non-finite rate, or an output target was harmed (`--replay-output CASE` replays one of
//! those).

use std::time::Duration;

use anyhow::Context;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let mut seconds = 60.0f64;
    let mut seed = 1u64;
    let mut replay = None;
    let mut replay_output = None;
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
            "--replay-output" => {
                replay_output = Some(
                    args.next()
                        .context("--replay-output needs a case number")?
                        .parse::<u64>()
                        .context("--replay-output: expected a case number")?,
                )
            }
            other => anyhow::bail!(
                "unknown argument `{other}` (expected --seconds S, --seed N, --replay CASE, --replay-output CASE)"
            ),
        }
    }
    anyhow::ensure!(
        seconds.is_finite() && seconds > 0.0,
        "--seconds: expected a positive number, found {seconds}"
    );
    let report = match (replay, replay_output) {
        (_, Some(case)) => {
            eprintln!("replaying output case {case} of seed {seed} ...");
            raig_fuzz::replay_output(seed, case)
        }
        (Some(case), None) => {
            eprintln!("replaying case {case} of seed {seed} ...");
            raig_fuzz::replay(seed, case)
        }
        (None, None) => {
            eprintln!("fuzzing for {seconds} s from seed {seed} ...");
            raig_fuzz::run(Duration::from_secs_f64(seconds), seed)
        }
    };
    println!(
        "{} inputs (csv {}, filter-toml {}, sim-toml {}, frames {}, array-toml {}, outputs {}); {} failures",
        report.total(),
        report.cases[0],
        report.cases[1],
        report.cases[2],
        report.cases[3],
        report.cases[4],
        report.cases[5],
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
