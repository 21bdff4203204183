//! Output folder handling (nothing earlier is overwritten without --force; files are written
//! under a temporary name and renamed), CSV writing, and progress reporting.

use crate::error::{Error, Result};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files a run writes; an output folder holding any of them holds earlier results.
pub const RESULT_FILES: &[&str] = &["summary.json", "history.csv", "particles.csv", "specimen.spall"];

/// An output folder opened for a run.
pub struct OutDir {
    pub path: PathBuf,
}

impl OutDir {
    /// Creates `path` if needed; refuses when it holds earlier results unless `force`.
    pub fn open(path: &Path, force: bool) -> Result<OutDir> {
        if path.exists() {
            if !path.is_dir() {
                return Err(Error::Invalid(format!("--out {} exists and is not a folder", path.display())));
            }
            let existing: Vec<&str> = RESULT_FILES.iter().copied().filter(|f| path.join(f).exists()).collect();
            if !existing.is_empty() && !force {
                return Err(Error::OutputExists {
                    path: path.to_path_buf(),
                    what: existing.join(", "),
                });
            }
        } else {
            std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))?;
        }
        Ok(OutDir { path: path.to_path_buf() })
    }

    /// A file being written under a temporary name, renamed into place by `finish`.
    pub fn create(&self, name: &str) -> Result<AtomicFile> {
        let fin = self.path.join(name);
        let tmp = self.path.join(format!(".{name}.tmp"));
        let f = std::fs::File::create(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(AtomicFile {
            w: std::io::BufWriter::new(f),
            tmp,
            fin,
        })
    }

    /// Writes a whole file atomically.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        let mut f = self.create(name)?;
        f.write_all(bytes)?;
        f.finish()
    }
}

pub struct AtomicFile {
    w: std::io::BufWriter<std::fs::File>,
    tmp: PathBuf,
    fin: PathBuf,
}

impl AtomicFile {
    pub fn write_all(&mut self, b: &[u8]) -> Result<()> {
        self.w.write_all(b).map_err(|e| Error::io(&self.tmp, e))
    }
    pub fn line(&mut self, s: &str) -> Result<()> {
        self.write_all(s.as_bytes())?;
        self.write_all(b"\n")
    }
    pub fn flush(&mut self) -> Result<()> {
        self.w.flush().map_err(|e| Error::io(&self.tmp, e))
    }
    pub fn finish(mut self) -> Result<()> {
        self.flush()?;
        std::fs::rename(&self.tmp, &self.fin).map_err(|e| Error::io(&self.fin, e))
    }
}

/// Progress on stderr: a bar with steps/s and ETA on a terminal, plain lines otherwise.
pub struct Progress {
    total: u64,
    start: Instant,
    last: Instant,
    tty: bool,
    quiet: bool,
    label: String,
}

impl Progress {
    pub fn new(label: &str, total: u64, quiet: bool) -> Progress {
        let now = Instant::now();
        Progress {
            total,
            start: now,
            last: now,
            tty: std::io::stderr().is_terminal(),
            quiet,
            label: label.to_string(),
        }
    }

    pub fn update(&mut self, done: u64) {
        if self.quiet {
            return;
        }
        let now = Instant::now();
        let since = now.duration_since(self.last).as_secs_f64();
        let finished = done >= self.total;
        if !finished && since < if self.tty { 0.2 } else { 10.0 } {
            return;
        }
        self.last = now;
        let el = now.duration_since(self.start).as_secs_f64().max(1e-9);
        let rate = done as f64 / el;
        let eta = if rate > 0.0 {
            (self.total - done.min(self.total)) as f64 / rate
        } else {
            0.0
        };
        let frac = done as f64 / self.total.max(1) as f64;
        if self.tty {
            let width = 30;
            let fill = ((frac * width as f64) as usize).min(width);
            eprint!(
                "\r{} [{}{}] {:>5.1}% {}/{} steps  {:.0} steps/s  ETA {}   ",
                self.label,
                "=".repeat(fill),
                " ".repeat(width - fill),
                frac * 100.0,
                done,
                self.total,
                rate,
                hms(eta)
            );
            if finished {
                eprintln!();
            }
        } else {
            eprintln!(
                "{}: {}/{} steps ({:.1}%), {:.0} steps/s, ETA {}",
                self.label,
                done,
                self.total,
                frac * 100.0,
                rate,
                hms(eta)
            );
        }
    }
}

fn hms(s: f64) -> String {
    let s = s.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}
