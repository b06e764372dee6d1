//! The `axlediag` binary: parse, run, exit code.

use std::process::ExitCode;

use clap::Parser;

mod cli;

// See Cargo.toml: the analysis allocates and frees multi-megabyte buffers per channel and block.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`axlediag analyze data/ | head`)
    // would panic; a command-line tool should just stop, as every Unix filter does.
    #[cfg(unix)]
    // SAFETY: setting a signal disposition to SIG_DFL at startup, before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = cli::Cli::parse();
    match cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", cli::error_text(&e));
            ExitCode::from(2)
        }
    }
}
