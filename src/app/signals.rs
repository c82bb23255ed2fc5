//! SIGINT and SIGTERM (the `signal-hook` crate).
//!
//! For a render ([`Signals::install`]) the first signal sets a flag that the
//! render loop checks before each tile (it stops after the tiles in flight,
//! then the command writes the checkpoint and the image so far); a second
//! one ends the process at once with status 128 + signal. For the other
//! commands ([`exit_on_signal`]) the first signal ends the process so.
//!
//! Ending the process is left to a watcher thread, woken through a socket
//! by the handler, rather than done inside the handler: it first removes
//! the temporary file of every staged write in flight
//! ([`output::abandon_staged_writes`]), holding the lock under which writes
//! create and rename them, so an existing output or checkpoint is either
//! the old file or the complete new one and no `.NAME.tmp-PID` is left
//! (hostile round 14a F4: a second signal during the checkpoint's write
//! left them; round 14c F1: `voltrace phase` killed by SIGTERM left its
//! empty temporary file).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

use crate::error::{Error, Result};
#[cfg(unix)]
use crate::output;

/// Installed handlers and what they saw.
pub struct Signals {
    /// Set by the first signal.
    pub flag: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

impl Signals {
    /// Installs the handlers for SIGINT and SIGTERM for a render (for the
    /// rest of the process): the first signal sets [`Signals::flag`], the
    /// second ends the process.
    pub fn install() -> Result<Self> {
        watch(2)
    }

    /// The signal received, if any.
    pub fn received(&self) -> Option<i32> {
        match self.signal.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// Installs handlers for SIGINT and SIGTERM (for the rest of the process)
/// that end it at the first signal with status 128 + signal, after removing
/// the temporary files of staged writes: for the commands that have no
/// partial result to save (`phase`, `merge`, `compare`, `study`).
pub fn exit_on_signal() -> Result<()> {
    watch(1).map(|_| ())
}

/// Installs the handlers; the `fatal`-th signal ends the process.
#[cfg(unix)]
fn watch(fatal: usize) -> Result<Signals> {
    let fail = |e: std::io::Error| Error::Usage(format!("cannot install signal handlers: {e}"));
    let flag = Arc::new(AtomicBool::new(false));
    let signal = Arc::new(AtomicUsize::new(0));
    use std::io::Read;
    let (mut rx, tx) = std::os::unix::net::UnixStream::pair().map_err(fail)?;
    for sig in [SIGINT, SIGTERM] {
        // In this order: the signal's number is stored before the watcher
        // is woken to read it.
        signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize).map_err(fail)?;
        signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(fail)?;
        signal_hook::low_level::pipe::register(sig, tx.try_clone().map_err(fail)?).map_err(fail)?;
    }
    let seen = Arc::clone(&signal);
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let mut count = 0;
            let mut buf = [0u8; 16];
            loop {
                match rx.read(&mut buf) {
                    Ok(0) => return,
                    Ok(n) => count += n,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(_) => return,
                }
                if count >= fatal {
                    let sig = seen.load(Ordering::SeqCst) as i32;
                    output::abandon_staged_writes(128 + sig);
                }
            }
        })
        .map_err(fail)?;
    Ok(Signals { flag, signal })
}

/// Elsewhere (no socket to wake a watcher with): the `fatal`-th signal
/// ends the process from the handler, leaving the temporary files of the
/// writes in flight.
#[cfg(not(unix))]
fn watch(fatal: usize) -> Result<Signals> {
    let fail = |e: std::io::Error| Error::Usage(format!("cannot install signal handlers: {e}"));
    let flag = Arc::new(AtomicBool::new(fatal == 1));
    let signal = Arc::new(AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        // The shutdown handler runs first and sees the flag only if an
        // earlier signal (or `fatal == 1`) set it.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&flag))
            .map_err(fail)?;
        signal_hook::flag::register_usize(sig, Arc::clone(&signal), sig as usize).map_err(fail)?;
        signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(fail)?;
    }
    Ok(Signals { flag, signal })
}

/// A signal's name for messages.
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
