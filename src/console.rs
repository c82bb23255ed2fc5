//! The process's two text streams, written without panicking.
//!
//! `println!` and `eprintln!` panic when their stream cannot be written
//! (`> /dev/full`, `2> /dev/full`, a pipe whose reader has gone: Rust
//! ignores SIGPIPE, so the write fails with `EPIPE`), and the process ended
//! with status 101 (hostile round 14c F3), even after a render had written
//! its image. Every line voltrace prints goes through one of two functions
//! instead, chosen by what the line is:
//!
//! - [`out`]: a command's *result* on stdout (`render --pixel`'s estimate,
//!   `compare`'s metrics). A failed write is an error ([`Error::Stdout`])
//!   that the command returns: a result nobody received is not a success.
//! - [`diag`]: *diagnostics* on stderr (warnings, the summary, `wrote ...`,
//!   the final `error:` line). A failed write is ignored: the messages are
//!   about the work, not the work itself, so a render whose stderr is full
//!   or closed still writes its image and exits with the render's status.
//!
//! The progress bar (indicatif) and the JSON progress lines
//! ([`crate::progress`]) ignore write errors the same way. Use the macros
//! [`out!`](crate::out) and [`diag!`](crate::diag); `clippy::print_stdout`
//! and `clippy::print_stderr` are denied in the crate so that no
//! `println!` comes back.

use std::io::Write;

use crate::error::{Error, Result};

/// Writes one line of a command's result to stdout and flushes it; a failed
/// write is [`Error::Stdout`].
pub fn out(args: std::fmt::Arguments<'_>) -> Result<()> {
    let mut o = std::io::stdout().lock();
    o.write_fmt(args)
        .and_then(|()| o.write_all(b"\n"))
        .and_then(|()| o.flush())
        .map_err(Error::Stdout)
}

/// Writes one line of diagnostics to stderr, ignoring a failure (see the
/// module docs: diagnostics never stop the work they describe).
pub fn diag(args: std::fmt::Arguments<'_>) {
    let mut e = std::io::stderr().lock();
    let _ = e
        .write_fmt(args)
        .and_then(|()| e.write_all(b"\n"))
        .and_then(|()| e.flush());
}

/// `println!` that returns a [`crate::error::Result`] instead of panicking
/// ([`console::out`](crate::console::out)).
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::console::out(::std::format_args!($($arg)*))
    };
}

/// `eprintln!` that ignores a failed write instead of panicking
/// ([`console::diag`](crate::console::diag)).
#[macro_export]
macro_rules! diag {
    ($($arg:tt)*) => {
        $crate::console::diag(::std::format_args!($($arg)*))
    };
}
