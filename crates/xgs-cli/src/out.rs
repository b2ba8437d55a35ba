//! Standard output that reports write errors instead of panicking: a reader that closes the
//! pipe early (`xgs eval traj … | head`) ends the program quietly, a full disk is an error.

use std::io::Write;

/// Writes `args` to stdout; the error says it was stdout that failed.
pub fn write_fmt(args: std::fmt::Arguments) -> anyhow::Result<()> {
    std::io::stdout()
        .lock()
        .write_fmt(args)
        .map_err(|e| anyhow::Error::new(e).context("writing to standard output"))
}

/// Flushes stdout (a buffered tail would otherwise be lost silently at exit).
pub fn flush() -> anyhow::Result<()> {
    std::io::stdout()
        .flush()
        .map_err(|e| anyhow::Error::new(e).context("writing to standard output"))
}

/// True when the error is a write into a closed pipe.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `println!` that returns an error (use with `?`).
#[macro_export]
macro_rules! outln {
    () => { $crate::out::write_fmt(format_args!("\n")) };
    ($($t:tt)*) => { $crate::out::write_fmt(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` that returns an error (use with `?`).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::out::write_fmt(format_args!($($t)*)) };
}
