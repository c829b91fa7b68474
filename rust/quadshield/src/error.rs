//! Typed errors of the engine. Bindings map each variant once to a Python exception
//! (the rule is in [`crate::schema`]: unknown key, wrong type, value out of range).

use thiserror::Error;

/// Everything the engine can refuse. An infeasible QP or a diverged vehicle is *not* an error:
/// those are statuses reported per vehicle so that the rest of a batch goes on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A setting or argument is out of its domain. `name` is the argument as the user spells it.
    #[error("invalid value for `{name}`: {reason}")]
    InvalidArgument {
        /// The argument or key as the user typed it, with its path.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An array has the wrong length or shape.
    #[error("`{name}` has the wrong shape: expected {expected}, got {got}")]
    Shape {
        /// The argument.
        name: String,
        /// The shape it must have.
        expected: String,
        /// What it had.
        got: String,
    },
    /// A value of the wrong type (a string where a number belongs, say).
    #[error("`{name}` must be {expected}, got {got}")]
    Type {
        /// The key as the user typed it, with its path.
        name: String,
        /// What it must be, in words.
        expected: String,
        /// The type it had.
        got: String,
    },
    /// A key the settings do not have.
    #[error("unknown {noun} `{name}`; expected one of {expected}")]
    UnknownKey {
        /// What the settings call a key ("setting", "MPC setting", "field").
        noun: String,
        /// The key as the user typed it, with its path.
        name: String,
        /// The keys there are, comma-separated.
        expected: String,
    },
}

impl Error {
    /// An [`Error::InvalidArgument`].
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }
    /// An [`Error::Shape`].
    pub fn shape(
        name: impl Into<String>,
        expected: impl Into<String>,
        got: impl Into<String>,
    ) -> Self {
        Error::Shape {
            name: name.into(),
            expected: expected.into(),
            got: got.into(),
        }
    }
}

/// The engine's result type.
pub type Result<T> = std::result::Result<T, Error>;
