//! Input and output: configuration, CSV tables, the run summary.

pub mod checkpoint;
pub mod config;
pub mod rundir;
pub mod vtk;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// A line on standard error. A failed write (a closed terminal, a dead pipe, a full disk) is
/// dropped: a run keeps going, and its run.log has every line the terminal would have shown.
pub fn eprint_line(line: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// Standard output was closed by its reader (`deltasph cases --keys | head -1`): the command
/// stops writing and exits quietly with 0, as a filter is expected to.
#[derive(Debug, thiserror::Error)]
#[error("standard output was closed")]
pub struct StdoutClosed;

/// Write `text` to standard output: a closed pipe is [`StdoutClosed`], another failure (a full
/// disk) an error that says so.
pub fn print_out(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(StdoutClosed.into()),
        Err(e) => Err(anyhow::anyhow!("cannot write to standard output: {e}")),
    }
}

/// [`print_out`] of one line.
pub fn println_out(line: &str) -> anyhow::Result<()> {
    print_out(&format!("{line}\n"))
}

/// A CSV table written row by row and flushed after every row, so a killed run keeps its rows.
pub struct CsvWriter {
    /// None: a sink (the ranks but the first of a distributed run keep the counts and hashes
    /// of the table rank 0 writes).
    w: Option<BufWriter<File>>,
    columns: usize,
    bytes: u64,
    /// FNV-1a of everything written (header included): checkpoints record it.
    hash: u64,
}

impl CsvWriter {
    pub fn create(path: &Path, header: &[&str]) -> std::io::Result<Self> {
        let mut w = BufWriter::new(File::create(path)?);
        let head = format!("{}\n", header.join(","));
        w.write_all(head.as_bytes())?;
        w.flush()?;
        Ok(Self {
            w: Some(w),
            columns: header.len(),
            bytes: head.len() as u64,
            hash: checkpoint::fnv1a(head.as_bytes()),
        })
    }

    /// A sink that continues a table of `bytes` bytes whose hash is `hash` (a resumed run).
    pub fn sink_at(header: &[&str], bytes: u64, hash: u64) -> Self {
        Self {
            w: None,
            columns: header.len(),
            bytes,
            hash,
        }
    }

    /// A table that is not written: its length and hash follow the rows as if it were.
    pub fn sink(header: &[&str]) -> Self {
        let head = format!("{}\n", header.join(","));
        Self {
            w: None,
            columns: header.len(),
            bytes: head.len() as u64,
            hash: checkpoint::fnv1a(head.as_bytes()),
        }
    }

    /// Check that `path` can be continued from a checkpoint (its header, at least `keep` bytes,
    /// the hash of those bytes), without touching it.
    pub fn check_resumable(
        path: &Path,
        header: &[&str],
        keep: u64,
        hash: u64,
    ) -> std::io::Result<()> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
        let data = std::fs::read(path)?;
        let head = format!("{}\n", header.join(","));
        if !data.starts_with(head.as_bytes()) || keep < head.len() as u64 {
            return Err(bad(format!(
                "{} does not start with the expected header",
                path.display()
            )));
        }
        if (data.len() as u64) < keep {
            return Err(bad(format!(
                "{} is shorter ({} bytes) than at the checkpoint ({keep} bytes)",
                path.display(),
                data.len()
            )));
        }
        if checkpoint::fnv1a(&data[..keep as usize]) != hash {
            return Err(bad(format!(
                "{} is not the file this checkpoint's run wrote (its first {keep} bytes differ): \
                 another run's output, or an edited file",
                path.display()
            )));
        }
        Ok(())
    }

    /// Continue a table: cut the file at `keep` bytes (the length at a checkpoint) and append.
    /// The header must be the one the file starts with.
    pub fn resume(path: &Path, header: &[&str], keep: u64) -> std::io::Result<Self> {
        let head = format!("{}\n", header.join(","));
        let mut start = vec![0u8; head.len()];
        {
            use std::io::Read;
            let mut f = File::open(path)?;
            f.read_exact(&mut start)?;
        }
        if start != head.as_bytes() || keep < head.len() as u64 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{} does not start with the expected header", path.display()),
            ));
        }
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        if f.metadata()?.len() < keep {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{} is shorter than at the checkpoint", path.display()),
            ));
        }
        f.set_len(keep)?;
        let mut f = f;
        use std::io::Seek;
        f.seek(std::io::SeekFrom::End(0))?;
        let hash = {
            use std::io::Read;
            let mut prefix = vec![0u8; keep as usize];
            File::open(path)?.read_exact(&mut prefix)?;
            checkpoint::fnv1a(&prefix)
        };
        Ok(Self {
            w: Some(BufWriter::new(f)),
            columns: header.len(),
            bytes: keep,
            hash,
        })
    }

    /// The length of `path`'s header and first `rows` rows (an error if it has fewer rows, or
    /// another header), without touching it.
    pub fn rows_length(path: &Path, header: &[&str], rows: usize) -> std::io::Result<u64> {
        let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
        let data = std::fs::read(path)?;
        let head = format!("{}\n", header.join(","));
        if !data.starts_with(head.as_bytes()) {
            return Err(bad(format!(
                "{} does not start with the expected header",
                path.display()
            )));
        }
        let mut keep = 0usize;
        for _ in 0..=rows {
            match data[keep..].iter().position(|&b| b == b'\n') {
                Some(k) => keep += k + 1,
                None => {
                    return Err(bad(format!(
                        "{} has fewer than the {rows} rows it had at the checkpoint",
                        path.display()
                    )));
                }
            }
        }
        Ok(keep as u64)
    }

    /// Continue a table written beside another one row for row (a resumed run): keep its
    /// header and first `rows` rows, cut the rest, append.
    pub fn resume_rows(path: &Path, header: &[&str], rows: usize) -> std::io::Result<Self> {
        let keep = Self::rows_length(path, header, rows)?;
        Self::resume(path, header, keep)
    }

    /// The number of rows (lines after the header) in the first `bytes` bytes of `path`.
    pub fn rows_in(path: &Path, bytes: u64) -> std::io::Result<usize> {
        let data = std::fs::read(path)?;
        let end = (bytes as usize).min(data.len());
        Ok(data[..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            .saturating_sub(1))
    }

    /// Bytes written so far (header included).
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// FNV-1a of the bytes written so far.
    pub fn hash(&self) -> u64 {
        self.hash
    }

    /// One row of numbers, in shortest round-trip form.
    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        let mut line = String::with_capacity(24 * values.len());
        for (k, v) in values.iter().enumerate() {
            if k > 0 {
                line.push(',');
            }
            if v.fract() == 0.0 && v.abs() < 1e15 {
                line.push_str(&format!("{}", *v as i64));
            } else {
                line.push_str(&format!("{v:e}"));
            }
        }
        line.push('\n');
        self.bytes += line.len() as u64;
        self.hash = checkpoint::fnv1a_extend(self.hash, line.as_bytes());
        match &mut self.w {
            Some(w) => {
                w.write_all(line.as_bytes())?;
                w.flush()
            }
            None => Ok(()),
        }
    }
}

/// Write `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(path, |f| f.write_all(bytes))
}

/// [`write_atomic`] of what `write` writes into the temporary file.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut File) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f = File::create(&tmp)?;
        write(&mut f)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// Read a CSV written by [`CsvWriter`] into (header, rows).
pub fn read_csv(path: &Path) -> std::io::Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split(',')
        .map(|s| s.to_string())
        .collect();
    let mut rows = Vec::new();
    for (n, l) in lines.enumerate() {
        let bad = |m: String| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{}: line {}: {m}", path.display(), n + 2),
            )
        };
        let row = l
            .split(',')
            .map(|s| s.parse::<f64>())
            .collect::<Result<Vec<f64>, _>>()
            .map_err(|e| bad(format!("{e} (a truncated or edited row)")))?;
        // (a row cut short, by a full disk or a killed run, reads as fewer numbers)
        if row.len() != header.len() {
            return Err(bad(format!(
                "{} values where the header has {} columns (a truncated or edited row)",
                row.len(),
                header.len()
            )));
        }
        rows.push(row);
    }
    Ok((header, rows))
}
