//! `ground-robot-raig`: the `raig` command with this crate's `commanded-turns` motion model
//! linked in, every subcommand as raig's own (`filter`, `experiment`, `tune`, `--stream`).

fn main() -> std::process::ExitCode {
    raig_example_ground_robot::link();
    raig_cli::run()
}
