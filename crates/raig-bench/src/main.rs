//! The `raig` command: fuse, inspect and characterise gyro-array recordings.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
