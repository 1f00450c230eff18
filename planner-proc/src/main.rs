//! `planner-proc`: see [`planner_proc::cli`].
fn main() -> std::process::ExitCode {
    planner_proc::cli::main()
}
