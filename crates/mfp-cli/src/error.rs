//! One-line errors for the command line, and the mapping of `mfp-core` errors onto the user's
//! files and agent ids.

use std::fmt;

use mfp_core::MfpError;

/// A failure to report as `mfp-cli: error: <message>` on one line.
#[derive(Debug)]
pub struct CliError(pub String);

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Keep the report to a single line whatever the source text holds.
        let one_line: String = self
            .0
            .chars()
            .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
            .collect();
        f.write_str(&one_line)
    }
}

pub type CliResult<T> = Result<T, CliError>;

/// `Err(CliError(format!(...)))`.
#[macro_export]
macro_rules! fail {
    ($($arg:tt)*) => {
        return Err($crate::error::CliError(format!($($arg)*)))
    };
}

/// Which file a core error is about, and how to name agent indices.
pub struct Context<'a> {
    pub scene: &'a str,
    /// File holding the futures (`--futures`), if any.
    pub futures: Option<&'a str>,
    /// File holding the plans (`--given`), if any.
    pub given: Option<&'a str>,
    /// Display form of each agent's id, by index.
    pub ids: &'a [String],
}

impl Context<'_> {
    fn agent(&self, n: usize) -> String {
        match self.ids.get(n) {
            Some(id) => format!("agent {n} (id {id})"),
            None => format!("agent {n}"),
        }
    }

    /// A core error raised while predicting or evaluating, located in the user's files.
    pub fn core(&self, e: MfpError) -> CliError {
        let msg = match e {
            MfpError::EmptyScene => format!("{}: scene has no agents", self.scene),
            MfpError::Agent { agent, reason } => {
                format!("{}: {}: {reason}", self.scene, self.agent(agent))
            }
            MfpError::Neighbor { agent, reason } => {
                format!(
                    "{}: neighbors of {}: {reason}",
                    self.scene,
                    self.agent(agent)
                )
            }
            MfpError::Argument { argument, reason } => self.argument(&argument, &reason),
            MfpError::AgentArgument {
                argument,
                agent,
                reason,
            } => self.argument(&argument, &format!("{}: {reason}", self.agent(agent))),
            other => other.to_string(),
        };
        CliError(msg)
    }

    /// An argument's error, in the file that holds the argument when there is one.
    fn argument(&self, argument: &str, reason: &str) -> String {
        let file = match argument {
            "given" => self.given,
            "futures" => self.futures,
            _ => None,
        };
        match file {
            Some(f) => format!("{f}: {reason}"),
            None => format!("{}: {argument}: {reason}", self.scene),
        }
    }
}

/// A core error raised while loading a model file.
pub fn model_error(e: MfpError) -> CliError {
    match e {
        MfpError::Io { path, message, .. } => CliError(format!("{path}: cannot read: {message}")),
        other => CliError(other.to_string()),
    }
}
