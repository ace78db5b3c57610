//! Standard output for every command: a closed pipe (`| head`) ends the command quietly with exit
//! status 0, any other write error (a full disk: `> /dev/full`) is an error naming standard output
//! (exit 1). Never a panic — which `println!` gives on both. Commands print with [`outln!`] (one
//! flushed line, `?` on the result) or, for many lines, through [`Out`].

use std::io::{BufWriter, ErrorKind, Stdout, Write};

/// The reader of standard output went away (EPIPE): the command stops and exits 0, saying nothing.
#[derive(Debug, thiserror::Error)]
#[error("standard output was closed")]
pub struct StdoutClosed;

/// A write error on standard output as the command's error: [`StdoutClosed`] for a closed pipe.
pub fn stdout_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == ErrorKind::BrokenPipe {
        StdoutClosed.into()
    } else {
        anyhow::anyhow!("cannot write to standard output: {e}")
    }
}

/// Writes formatted text to standard output and flushes it.
pub fn write_stdout(args: std::fmt::Arguments<'_>) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.flush())
        .map_err(stdout_error)
}

/// `println!` that returns `anyhow::Result<()>` instead of panicking (see the module docs).
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::output::write_stdout(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` that returns `anyhow::Result<()>` instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::output::write_stdout(format_args!($($arg)*))
    };
}

/// Whether the reader is still there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Written {
    Open,
    /// The pipe was closed (EPIPE): stop writing, and exit successfully.
    Closed,
}

/// Buffered standard output.
pub struct Out {
    inner: BufWriter<Stdout>,
    closed: bool,
}

impl Out {
    pub fn stdout() -> Self {
        Self {
            inner: BufWriter::with_capacity(1 << 16, std::io::stdout()),
            closed: false,
        }
    }

    fn outcome(&mut self, r: std::io::Result<()>) -> anyhow::Result<Written> {
        match r {
            Ok(()) => Ok(Written::Open),
            Err(e) if e.kind() == ErrorKind::BrokenPipe => {
                self.closed = true;
                Ok(Written::Closed)
            }
            Err(e) => Err(stdout_error(e)),
        }
    }

    /// Writes `text` as is.
    pub fn text(&mut self, text: &str) -> anyhow::Result<Written> {
        if self.closed {
            return Ok(Written::Closed);
        }
        let r = self.inner.write_all(text.as_bytes());
        self.outcome(r)
    }

    /// Writes `line` and a newline.
    pub fn line(&mut self, line: &str) -> anyhow::Result<Written> {
        if self.text(line)? == Written::Closed {
            return Ok(Written::Closed);
        }
        self.text("\n")
    }

    /// Flushes; call once at the end (a drop flushes without reporting).
    pub fn finish(&mut self) -> anyhow::Result<Written> {
        if self.closed {
            return Ok(Written::Closed);
        }
        let r = self.inner.flush();
        self.outcome(r)
    }
}
