//! The launcher's output: every line of every child prefixed with `[name] `, the launcher's own
//! lines with `[launch] `, whole lines only (one write per line under the stdout lock, so lines of
//! different children never interleave), colour only when asked for or stdout is a terminal.

use std::io::Write;

use tokio::io::{AsyncBufRead, AsyncBufReadExt};

/// Longest line passed through in one piece, bytes: a child writing more without a newline gets
/// it cut into lines of this size (bounded memory whatever it prints).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// Colours of the node labels (ANSI SGR), assigned in start order; red is left for errors.
const PALETTE: &[&str] = &["36", "32", "33", "35", "34", "96", "92", "93", "95", "94"];

/// Where prefixed lines go.
#[derive(Debug, Clone, Copy)]
pub struct Output {
    color: bool,
}

impl Output {
    /// Writes to stdout, with colour or not.
    pub fn new(color: bool) -> Output {
        Output { color }
    }

    /// Whether colour is on.
    pub fn color(&self) -> bool {
        self.color
    }

    /// One line of node `name` (the `idx`-th node, for its colour). Colour codes in `line` are
    /// removed when colour is off.
    pub fn node_line(&self, idx: usize, name: &str, line: &str) {
        let s = if self.color {
            let c = PALETTE[idx % PALETTE.len()];
            format!("\x1b[{c}m[{name}]\x1b[0m {line}\n")
        } else {
            format!("[{name}] {}\n", strip_ansi(line))
        };
        write_all(s.as_bytes());
    }

    /// One line of the launcher itself.
    pub fn launch(&self, line: &str) {
        let s = if self.color {
            format!("\x1b[1m[launch]\x1b[0m {line}\n")
        } else {
            format!("[launch] {line}\n")
        };
        write_all(s.as_bytes());
    }

    /// One line of the launcher about a failure (red when colour is on).
    pub fn launch_error(&self, line: &str) {
        let s = if self.color {
            format!("\x1b[1;31m[launch]\x1b[0m \x1b[31m{line}\x1b[0m\n")
        } else {
            format!("[launch] {line}\n")
        };
        write_all(s.as_bytes());
    }
}

fn write_all(b: &[u8]) {
    let mut out = std::io::stdout().lock();
    // A closed stdout (the reader of a pipe went away) must not stop the supervision.
    let _ = out.write_all(b);
    let _ = out.flush();
}

/// Removes ANSI escape sequences (CSI `ESC [ ... final`, OSC `ESC ] ... BEL|ESC \`, and
/// two-byte `ESC x`).
pub fn strip_ansi(s: &str) -> std::borrow::Cow<'_, str> {
    if !s.contains('\x1b') {
        return std::borrow::Cow::Borrowed(s);
    }
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '\x1b' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('[') => {
                for d in chars.by_ref() {
                    if ('\x40'..='\x7e').contains(&d) {
                        break;
                    }
                }
            }
            Some(']') => {
                while let Some(d) = chars.next() {
                    if d == '\x07' {
                        break;
                    }
                    if d == '\x1b' && chars.peek() == Some(&'\\') {
                        chars.next();
                        break;
                    }
                }
            }
            _ => {}
        }
    }
    std::borrow::Cow::Owned(out)
}

/// Reads one line (up to and without the `\n`, and a `\r` before it) into `buf`, at most
/// [`MAX_LINE_BYTES`]. Returns false at the end of the stream with nothing read.
pub async fn read_line<R: AsyncBufRead + Unpin>(
    r: &mut R,
    buf: &mut Vec<u8>,
) -> std::io::Result<bool> {
    buf.clear();
    loop {
        let avail = r.fill_buf().await?;
        if avail.is_empty() {
            return Ok(!buf.is_empty());
        }
        let room = MAX_LINE_BYTES - buf.len();
        let take = avail.len().min(room);
        if let Some(i) = avail[..take].iter().position(|&b| b == b'\n') {
            buf.extend_from_slice(&avail[..i]);
            r.consume(i + 1);
            if buf.last() == Some(&b'\r') {
                buf.pop();
            }
            return Ok(true);
        }
        buf.extend_from_slice(&avail[..take]);
        r.consume(take);
        if buf.len() >= MAX_LINE_BYTES {
            return Ok(true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_colour() {
        assert_eq!(strip_ansi("\x1b[32m INFO\x1b[0m ok"), " INFO ok");
        assert_eq!(strip_ansi("plain"), "plain");
        assert_eq!(strip_ansi("\x1b]0;title\x07x"), "x");
    }

    #[tokio::test]
    async fn lines_partial_and_long() {
        let mut data = b"one\r\ntwo\n".to_vec();
        data.extend(std::iter::repeat_n(b'x', MAX_LINE_BYTES + 10));
        data.extend(b"\nlast without newline");
        let mut r = tokio::io::BufReader::new(&data[..]);
        let mut buf = Vec::new();
        let mut lines = Vec::new();
        while read_line(&mut r, &mut buf).await.unwrap() {
            lines.push(buf.clone());
        }
        assert_eq!(lines[0], b"one");
        assert_eq!(lines[1], b"two");
        assert_eq!(lines[2].len(), MAX_LINE_BYTES);
        assert_eq!(lines[3].len(), 10);
        assert_eq!(lines[4], b"last without newline");
        assert_eq!(lines.len(), 5);
    }
}
