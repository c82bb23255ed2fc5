//! SIGINT and SIGTERM for a render (the `signal-hook` crate): the first one
//! sets a flag that the render loop checks before each tile (it stops after
//! the tiles in flight, then the command writes the checkpoint and the image
//! so far); a second one ends the process at once with status 128 + signal.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

use crate::error::{Error, Result};

/// Installed handlers and what they saw.
pub struct Signals {
    /// Set by the first signal.
    pub flag: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl Signals {
    /// Installs the handlers for SIGINT and SIGTERM (for the rest of the
    /// process).
    pub fn install() -> Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        let signal = Arc::new(AtomicUsize::new(0));
        let fail = |e: std::io::Error| Error::Usage(format!("cannot install signal handlers: {e}"));
        for sig in [SIGINT, SIGTERM] {
            // Order matters: the shutdown handler runs first and sees the
            // flag only if an earlier signal set it.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&flag))
                .map_err(fail)?;
            signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize)
                .map_err(fail)?;
            signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(fail)?;
        }
        Ok(Self { flag, signal })
    }

    /// The signal received, if any.
    pub fn received(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// A signal's name for messages.
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
