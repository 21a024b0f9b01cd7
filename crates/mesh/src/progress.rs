//! Progress reporting from libraries to whoever drives them.
//!
//! Libraries never print. Long passes call into a [`Progress`] implementation that the caller
//! (usually the CLI, with a progress bar) provides. [`NoProgress`] ignores everything.

/// Receives progress events from a running algorithm.
///
/// Implementations must be cheap: `advance` may be called from several threads.
pub trait Progress: Sync {
    /// A new named phase starts; `total` is the number of work units if known.
    fn phase(&self, _name: &str, _total: Option<u64>) {}
    /// `n` more work units of the current phase are done.
    fn advance(&self, _n: u64) {}
}

/// A [`Progress`] that ignores every event.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {}
