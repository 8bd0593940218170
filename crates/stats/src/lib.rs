//! chrono-stats: the statistics behind every interval chrono writes.
//!
//! One Student-t summary for everything: the evaluation returns of a run (over episodes, in the
//! training CSVs and `references.csv`) and the report's tables and bands (over seeds). What differs
//! between the two is only which 97.5% quantile of t the interval uses ([`Quantile`]).
//!
//! - [`summary`]: [`Summary`], [`summarize`], [`pool`] (per-task summaries into one, as if all
//!   episodes were one sample), [`mean`], [`sample_std`], [`t_ci95`].
//! - [`student_t`]: the distribution: [`student_t_cdf`], [`student_t_sf`], [`student_t_quantile`]
//!   for any real df > 0, and [`t975`], the tabulated 97.5% quantile of the evaluation summaries.
//! - [`special`]: [`ln_gamma`] and [`regularized_incomplete_beta`], which the distribution needs.
//! - [`welch`]: Welch's unequal-variance t-test.
//! - [`iqm`]: the interquartile mean and rliable's stratified bootstrap interval of it.
//!
//! Every function rejects empty, too-short and non-finite input with a typed [`Error`] instead of
//! returning NaN, so a NaN never reaches a CSV or a table. The special functions are written out
//! rather than pulled from a crate (`statrs` would bring `nalgebra` and, by default, a second
//! `rand`); they are checked against scipy in `tests/stats_reference.rs`.

pub mod error;
pub mod iqm;
pub mod special;
pub mod student_t;
pub mod summary;
pub mod welch;

pub use error::{Error, Result};
pub use iqm::{iqm, stratified_bootstrap_iqm, BootstrapCi};
pub use special::{ln_gamma, regularized_incomplete_beta};
pub use student_t::{student_t_cdf, student_t_quantile, student_t_sf, t975};
pub use summary::{mean, pool, sample_std, summarize, t_ci95, Quantile, Summary};
pub use welch::{welch_t_test, Welch};
