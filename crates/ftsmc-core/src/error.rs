//! Errors of the core: every variant names what was wrong and what is allowed.

/// Everything that can be wrong with a simulation request.
///
/// A run that diverges is *not* an error: it ends early and says so in
/// [`crate::simulate::Status`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A numeric parameter outside its allowed range (or not finite).
    #[error("parameter `{name}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The parameter's name in the vocabulary.
        name: String,
        /// The value given.
        value: f64,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A name that is not in the vocabulary.
    #[error("unknown parameter `{name}`; known parameters: {known}")]
    UnknownParameter {
        /// The name given.
        name: String,
        /// Every known name, comma-separated.
        known: String,
    },
    /// A text choice (friction law, reading, mode, run, controller) that is not one of its options.
    #[error("parameter `{name}` = {value:?} is not allowed: allowed {allowed}")]
    UnknownChoice {
        /// The parameter's name.
        name: String,
        /// The value given.
        value: String,
        /// The allowed options.
        allowed: String,
    },
    /// A numeric parameter given as text, or a choice given as a number.
    #[error("parameter `{name}` expects {expected}, got {got}")]
    WrongType {
        /// The parameter's name.
        name: String,
        /// What the parameter takes.
        expected: String,
        /// What was given.
        got: String,
    },
    /// A sweep spec that cannot run: a malformed field, a bad count or an impossible axis.
    #[error("sweep spec `{field}` is invalid: {reason}")]
    Spec {
        /// The field of the spec (e.g. `samples`, `axes[2] (m_c)`, `toml`).
        field: String,
        /// What is wrong and what is allowed.
        reason: String,
    },
    /// An explicit noise array with too few samples or a non-finite entry.
    #[error("parameter `noise` is invalid: {reason}")]
    Noise {
        /// What is wrong with it.
        reason: String,
    },
}

impl Error {
    /// The name of the parameter the error is about.
    pub fn parameter(&self) -> &str {
        match self {
            Error::OutOfRange { name, .. }
            | Error::UnknownParameter { name, .. }
            | Error::UnknownChoice { name, .. }
            | Error::WrongType { name, .. } => name,
            Error::Spec { field, .. } => field,
            Error::Noise { .. } => "noise",
        }
    }

    /// Shorthand for [`Error::OutOfRange`].
    pub fn out_of_range(name: &str, value: f64, allowed: impl Into<String>) -> Self {
        Error::OutOfRange { name: name.to_owned(), value, allowed: allowed.into() }
    }
}
