//! `mfp-cli`: import reference checkpoints, predict futures, evaluate likelihoods, replay MCAP
//! logs.
//!
//! Every failure exits non-zero with one line on stderr: `mfp-cli: error: <what, where>`. The
//! commands are in the library (`mfp_cli::cli`, `mfp_cli::commands`); this file parses, runs
//! and turns the outcome into an exit code.

#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::Parser;

use mfp_cli::cli::{Cli, COMMANDS};

/// clap's error as one line: its first paragraph (the error and any indented details).
fn usage_error(e: &clap::Error) -> String {
    let text = e.to_string();
    let first: Vec<&str> = text
        .lines()
        .map(str::trim)
        .skip_while(|l| l.is_empty())
        .take_while(|l| !l.is_empty() && !l.starts_with("Usage:"))
        .collect();
    let first = first.join(" ");
    first.strip_prefix("error: ").unwrap_or(&first).to_string()
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".to_string());
        let msg = msg.replace('\n', " ");
        eprintln!("mfp-cli: error: internal error (please report): {msg}");
    }));
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
                    let _ = e.print();
                    return ExitCode::SUCCESS;
                }
                ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
                    eprintln!("mfp-cli: error: no command given: {COMMANDS} (see mfp-cli --help)");
                    return ExitCode::from(2);
                }
                _ => {}
            }
            eprintln!("mfp-cli: error: {} (see mfp-cli --help)", usage_error(&e));
            return ExitCode::from(2);
        }
    };
    match std::panic::catch_unwind(|| cli.command.run()) {
        // An interrupted replay wrote a complete output, but did not process the whole log:
        // 128 + the signal's number, as shells report a signal.
        Ok(Ok(outcome)) => ExitCode::from(outcome.exit_status()),
        Ok(Err(e)) => {
            eprintln!("mfp-cli: error: {e}");
            ExitCode::FAILURE
        }
        Err(_) => ExitCode::from(101),
    }
}
