//! The `jamflow` binary: the command line of [`cli`].

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
