//! The worker threads of a batch or a controller.

use crate::error::{Error, Result};

/// `None`: rayon's global pool (returns `None`); `Some(n)`: a pool of its own with n ≥ 1 threads.
/// Results never depend on the choice: every vehicle's work is independent.
pub(crate) fn pool(num_threads: Option<usize>) -> Result<Option<rayon::ThreadPool>> {
    match num_threads {
        None => Ok(None),
        Some(0) => Err(Error::invalid("num_threads", "expected >= 1, got 0")),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Some)
            .map_err(|e| Error::invalid("num_threads", e.to_string())),
    }
}
