//! Output folder handling (nothing earlier is overwritten without --force; files are written
//! under a temporary name and renamed into place, and the temporary file is removed when the
//! write fails), CSV writing, and progress reporting.

use crate::error::{Error, Result};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Files a run writes; an output folder holding any of them holds earlier results.
pub const RESULT_FILES: &[&str] = &["summary.json", "history.csv", "particles.csv", "specimen.spall"];

/// Every result file a run or a generation may write (the checkpoint aside, which is checked
/// against its scenario when resumed).
pub const OUTPUT_FILES: &[&str] = &[
    "summary.json",
    "history.csv",
    "particles.csv",
    "bonds.csv",
    "events.csv",
    "specimen.spall",
];

/// The marker of a folder whose run has not ended: while it is there, results beside it may be
/// an earlier run's (after `--force`) or missing.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// An output folder opened for a run.
pub struct OutDir {
    pub path: PathBuf,
    written: std::cell::RefCell<Vec<String>>,
}

impl OutDir {
    /// Creates `path` if needed; refuses when it holds earlier results unless `force`.
    pub fn open(path: &Path, force: bool) -> Result<OutDir> {
        if path.exists() {
            if !path.is_dir() {
                return Err(Error::input("--out", format!("{} exists and is not a folder", path.display())));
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
        let marker = path.join(INCOMPLETE);
        let text = format!(
            "spall {} started a run here (process {}); until it ends and removes this file, the results \
             beside it are incomplete or an earlier run's.\n",
            env!("CARGO_PKG_VERSION"),
            std::process::id()
        );
        write_atomic(&marker, text.as_bytes())?;
        Ok(OutDir {
            path: path.to_path_buf(),
            written: Default::default(),
        })
    }

    /// Ends the run (completed or failed, its summary.json written): result files an earlier run
    /// left that this one did not write are removed, then the INCOMPLETE marker.
    pub fn close(self) -> Result<()> {
        let written = self.written.borrow();
        for f in OUTPUT_FILES.iter().filter(|f| !written.iter().any(|w| w == *f)) {
            let p = self.path.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
            }
        }
        let marker = self.path.join(INCOMPLETE);
        std::fs::remove_file(&marker).map_err(|e| Error::io(&marker, e))
    }

    /// Notes `name` as written by this run (files saved other than through `create`).
    pub fn wrote(&self, name: &str) {
        self.written.borrow_mut().push(name.to_string());
    }

    /// A file being written under the temporary name `.NAME.tmp` (which an interrupted run
    /// leaves for `--resume` to read), renamed into place by `finish`; dropped unfinished (an
    /// error), the temporary file is removed.
    pub fn create(&self, name: &str) -> Result<AtomicFile> {
        self.wrote(name);
        let fin = self.path.join(name);
        let tmp = self.path.join(format!(".{name}.tmp"));
        // a killed run's: whoever needs it has read it by now
        if tmp.exists() {
            std::fs::remove_file(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        let f = tempfile::Builder::new()
            .prefix(&format!(".{name}"))
            .suffix(".tmp")
            .rand_bytes(0)
            .tempfile_in(&self.path)
            .map_err(|e| Error::io(&tmp, e))?;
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
    w: std::io::BufWriter<tempfile::NamedTempFile>,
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
    pub fn finish(self) -> Result<()> {
        let f = self.w.into_inner().map_err(|e| Error::io(&self.tmp, e.into_error()))?;
        f.persist(&self.fin).map_err(|e| Error::io(&self.fin, e.error))?;
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, renamed into place;
/// on any error the temporary file is removed and an earlier file at `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut f = tempfile::Builder::new()
        .prefix(".spall-")
        .suffix(".partial")
        .tempfile_in(dir)
        .map_err(|e| Error::io(dir, e))?;
    f.write_all(bytes).map_err(|e| Error::io(f.path(), e))?;
    f.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Progress on stderr: a bar with steps/s and ETA on a terminal (indicatif), a plain line every
/// 10 s otherwise (CI logs, files). The rate counts from the first step reported, so a resumed
/// run's does not include the steps before its checkpoint. A phase that ends when it comes to
/// rest (`Progress::budget`) has no ETA: its total is the most steps it may take.
pub struct Progress {
    total: u64,
    /// The step and time of the first report, which the rate counts from.
    first: Option<(u64, Instant)>,
    last: Instant,
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    label: String,
    open_ended: bool,
}

impl Progress {
    /// A phase of `total` steps.
    pub fn new(label: &str, total: u64, quiet: bool) -> Progress {
        Progress::make(label, total, quiet, false)
    }

    /// A phase that ends when it comes to rest, within at most `max_steps`.
    pub fn budget(label: &str, max_steps: u64, quiet: bool) -> Progress {
        Progress::make(label, max_steps, quiet, true)
    }

    fn make(label: &str, total: u64, quiet: bool, open_ended: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            let template = if open_ended {
                "{msg} {pos} steps (at most {len})  {per_sec}  {elapsed_precise}"
            } else {
                "{msg} [{bar:30}] {percent:>3}% {pos}/{len} steps  {per_sec}  ETA {eta_precise}"
            };
            let style = indicatif::ProgressStyle::with_template(template)
                .expect("a valid progress template")
                .progress_chars("=> ");
            b.set_style(style);
            b.set_message(label.to_string());
            b
        });
        let now = Instant::now();
        Progress {
            total,
            first: None,
            last: now,
            bar,
            quiet,
            label: label.to_string(),
            open_ended,
        }
    }

    pub fn update(&mut self, done: u64) {
        if self.quiet {
            return;
        }
        let now = Instant::now();
        let (from, since) = *self.first.get_or_insert((done, now));
        let finished = done >= self.total;
        if let Some(bar) = &self.bar {
            bar.set_position(done.min(self.total));
            if done == from {
                // a resumed run's first report: the steps before it are not this run's rate
                bar.reset_eta();
            }
            if finished {
                bar.finish();
            }
            return;
        }
        if !finished && now.duration_since(self.last).as_secs_f64() < 10.0 {
            return;
        }
        self.last = now;
        let el = now.duration_since(since).as_secs_f64();
        // none until a second report: the steps of the first may be another process's (resumed)
        let rate = (done > from && el > 0.0).then(|| (done - from) as f64 / el);
        let per_s = rate.map_or(String::new(), |r| format!(", {r:.0} steps/s"));
        if self.open_ended {
            eprintln!("{}: {done} steps (at most {}){per_s}", self.label, self.total);
            return;
        }
        let eta = match rate {
            Some(r) if r > 0.0 => format!(", ETA {}", hms((self.total - done.min(self.total)) as f64 / r)),
            _ => String::new(),
        };
        let frac = done as f64 / self.total.max(1) as f64;
        eprintln!("{}: {}/{} steps ({:.1}%){per_s}{eta}", self.label, done, self.total, frac * 100.0,);
    }
}

fn hms(s: f64) -> String {
    let s = s.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}
