//! An agent's identity as a data source names it (an integer or a string), kept beside each
//! agent of an online scene so that predictions can be reported under the source's names.

use std::fmt;

/// An agent's identity as the source names it: an integer or a string.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AgentId {
    Int(i64),
    Str(String),
}

impl fmt::Display for AgentId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AgentId::Int(i) => write!(f, "{i}"),
            AgentId::Str(s) => f.write_str(s),
        }
    }
}

impl From<i64> for AgentId {
    fn from(v: i64) -> Self {
        AgentId::Int(v)
    }
}
impl From<u64> for AgentId {
    /// Integers beyond `i64::MAX` keep their decimal text.
    fn from(v: u64) -> Self {
        i64::try_from(v)
            .map(AgentId::Int)
            .unwrap_or_else(|_| AgentId::Str(v.to_string()))
    }
}
impl From<i32> for AgentId {
    fn from(v: i32) -> Self {
        AgentId::Int(v.into())
    }
}
impl From<u32> for AgentId {
    fn from(v: u32) -> Self {
        AgentId::Int(v.into())
    }
}
impl From<&str> for AgentId {
    fn from(v: &str) -> Self {
        AgentId::Str(v.to_string())
    }
}
impl From<String> for AgentId {
    fn from(v: String) -> Self {
        AgentId::Str(v)
    }
}
