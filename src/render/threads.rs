//! The worker pool of a render.

use crate::error::{Error, Result};

/// At most this many worker threads per core: more only adds scheduling and
/// start-up cost (`--threads 3000` took 42 s for a 0.06 s render).
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The thread count for a request of `n` threads on `cores` cores: `n`,
/// capped at [`MAX_THREADS_PER_CORE`] per core. Errors for 0.
pub fn thread_count(n: usize, cores: usize) -> Result<usize> {
    if n == 0 {
        return Err(Error::Usage("--threads 0: must be >= 1".into()));
    }
    Ok(n.min(MAX_THREADS_PER_CORE * cores.max(1)))
}

/// Runs `f` on a rayon pool of `threads` threads (all cores if `None`). A
/// request above [`MAX_THREADS_PER_CORE`] per core is capped, with a warning
/// on stderr. The image does not depend on the thread count.
pub fn with_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
        let used = thread_count(n, cores)?;
        if used < n {
            crate::diag!(
                "warning: --threads {n}: capped at {used} ({MAX_THREADS_PER_CORE} per core, \
                 {cores} cores)"
            );
        }
        builder = builder.num_threads(used);
    }
    let pool = builder
        .build()
        .map_err(|e| Error::Usage(format!("cannot start {threads:?} threads: {e}")))?;
    Ok(pool.install(f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_are_capped_per_core() {
        assert_eq!(thread_count(3000, 2).unwrap(), 8);
        assert_eq!(thread_count(3, 2).unwrap(), 3);
        assert_eq!(thread_count(1, 0).unwrap(), 1);
        assert!(thread_count(0, 2).is_err());
    }
}
