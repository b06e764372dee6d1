//! The `axlediag` binary: parse, run, exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = axlediag::cli::Cli::parse();
    match axlediag::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", axlediag::cli::error_text(&e));
            ExitCode::from(2)
        }
    }
}
