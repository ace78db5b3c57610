//! Standard output for every command: a closed pipe (`| head`) ends the output quietly, any other
//! write error (a full disk: `> /dev/full`) is an error naming the output. Never a panic — which
//! `println!` gives on both.

use std::io::{BufWriter, ErrorKind, Stdout, Write};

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

fn failed(e: std::io::Error) -> anyhow::Error {
    anyhow::anyhow!("cannot write to standard output: {e}")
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
            Err(e) => Err(failed(e)),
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
