//! The `cogniplan` command line: see `cogniplan --help`.

mod cli;

fn main() -> std::process::ExitCode {
    match cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::error_chain(e.as_ref()));
            std::process::ExitCode::FAILURE
        }
    }
}
