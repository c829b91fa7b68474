//! Typed errors of the engine. Bindings map each variant once to a Python exception.

use thiserror::Error;

/// Everything the engine can refuse. An infeasible QP or a diverged vehicle is *not* an error:
/// those are statuses reported per vehicle so that the rest of a batch goes on.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A setting or argument is out of its domain. `name` is the argument as the user spells it.
    #[error("invalid value for `{name}`: {reason}")]
    InvalidArgument { name: String, reason: String },
    /// An array has the wrong length or shape.
    #[error("`{name}` has the wrong shape: expected {expected}, got {got}")]
    Shape {
        name: String,
        expected: String,
        got: String,
    },
}

impl Error {
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidArgument {
            name: name.into(),
            reason: reason.into(),
        }
    }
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

pub type Result<T> = std::result::Result<T, Error>;

/// Fails unless `value` is finite and strictly positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("expected a finite number > 0, got {value}"),
        ))
    }
}

/// Fails unless `value` is finite and non-negative.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("expected a finite number >= 0, got {value}"),
        ))
    }
}

/// Fails unless `value` is finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("expected a finite number, got {value}"),
        ))
    }
}
