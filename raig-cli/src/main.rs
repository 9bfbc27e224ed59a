//! The `raig` command: fuse, inspect and characterise gyro-array recordings (all of it in
//! [`raig_cli::run`]).

fn main() -> std::process::ExitCode {
    raig_cli::run()
}
