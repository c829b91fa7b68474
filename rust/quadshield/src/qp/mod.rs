//! The small QPs of the shield and the two solvers of them:
//!
//! ```text
//!     min_x ½ ‖x − x0‖²   s.t.   a_jᵀ x ≥ b_j  (j = 0..m),   lo ≤ x ≤ hi
//! ```
//!
//! - [`Rows`]: the general rows, stored in blocks of four for the dense solver's scans;
//! - [`DenseQp`]: the exact dual active-set solver (Goldfarb–Idnani) the shield uses;
//! - [`clarabel_solve`]: the same problem handed to Clarabel, for comparison and tests;
//! - [`QpResult`], [`QpStatus`]: what either returns.

mod clarabel;
mod dense;
mod result;
mod rows;

pub use clarabel::{clarabel_solve, clarabel_solve_tol};
pub use dense::{solve, DenseQp, MAX_ITERATIONS};
pub use result::{QpResult, QpStatus};
pub use rows::Rows;
