//! [`ResultsStore`]: an experiment's `results.jsonl`, locked for one writer, each trial's result appended at
//! most once and synced before it is acknowledged; a torn last line is cut off on opening ([`TornTail`]), and
//! [`read_results`] reads the file without writing.

use super::result_line::TrialResultLine;
use std::collections::BTreeMap;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The results file in an experiment's output directory.
pub const RESULTS_FILE: &str = "results.jsonl";
/// Where a torn last line is kept after it is cut off the results file.
pub const TORN_FILE: &str = "results.jsonl.torn";

#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(
        "{path} already holds {count} results: pass --resume to continue that run, or choose another output directory"
    )]
    AlreadyExists { path: PathBuf, count: usize },
    #[error(
        "{path} line {line} holds a result of another experiment (file sha256 {found}), not of this one (sha256 {expected}): choose another output directory"
    )]
    OtherExperiment { path: PathBuf, line: usize, found: String, expected: String },
    #[error("{path} line {line} is not a result line ({message}); only a torn last line is repaired")]
    Corrupt { path: PathBuf, line: usize, message: String },
    #[error("cannot encode the result of trial {index}: {message}")]
    Encode { index: usize, message: String },
    #[error("{path} is in use by another explore process (a supervisor running on this directory?)")]
    Locked { path: PathBuf },
}

/// Takes an exclusive advisory lock on `file` for as long as it is open (released by the kernel
/// when the process ends, however it ends), so that two supervisors, or a supervisor and a
/// report's merge, never append to the same results file.
fn lock_exclusive(file: &File, path: &Path) -> Result<(), ResultsError> {
    // `flock(LOCK_EX | LOCK_NB)` on Linux.
    match file.try_lock() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => Err(ResultsError::Locked { path: path.to_path_buf() }),
        Err(std::fs::TryLockError::Error(source)) => {
            Err(ResultsError::Io { path: path.to_path_buf(), source })
        }
    }
}

/// The complete result lines of `dir/results.jsonl` without opening it for writing (a torn last
/// line is left alone and skipped): for looking at a run that is still going.
pub fn read_results(dir: &Path) -> Result<Vec<TrialResultLine>, ResultsError> {
    let path = super::RunDir::new(dir).results();
    let text = match fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(ResultsError::Io { path, source: e }),
    };
    let mut seen = std::collections::BTreeSet::new();
    let complete = match text.iter().rposition(|&b| b == b'\n') {
        Some(p) => &text[..=p],
        None => &[][..],
    };
    let mut out = Vec::new();
    for (i, raw) in complete.split(|&b| b == b'\n').enumerate() {
        if raw.iter().all(|b| b.is_ascii_whitespace()) {
            continue;
        }
        let line: TrialResultLine = std::str::from_utf8(raw)
            .map_err(|e| e.to_string())
            .and_then(|s| serde_json::from_str(s).map_err(|e| e.to_string()))
            .map_err(|message| ResultsError::Corrupt { path: path.clone(), line: i + 1, message })?;
        if seen.insert(line.index) {
            out.push(line);
        }
    }
    Ok(out)
}

/// A torn last line found (and cut off) when the results file was opened.
#[derive(Debug, Clone, PartialEq)]
pub struct TornTail {
    /// 1-based line number.
    pub line: usize,
    pub bytes: usize,
    /// Where its bytes were copied before it was cut off.
    pub saved_to: PathBuf,
}

/// What opening the results file found besides complete results.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpenReport {
    pub torn_tail: Option<TornTail>,
    /// Trial indices found more than once (the first result is kept).
    pub duplicates: Vec<usize>,
}

impl OpenReport {
    /// What a user is told of it, a line each, for the results file at `path`: a torn tail cut
    /// off (its trial runs again), trials found more than once.
    pub fn warnings(&self, path: &Path) -> Vec<String> {
        let mut lines = Vec::new();
        if let Some(torn) = &self.torn_tail {
            lines.push(format!(
                "{} ended in a torn line (line {}, {} bytes, from an interrupted write); cut it off (kept in {}) and its trial runs again",
                path.display(),
                torn.line,
                torn.bytes,
                torn.saved_to.display()
            ));
        }
        if !self.duplicates.is_empty() {
            lines.push(format!(
                "{} holds trials {:?} more than once; the first result of each is used",
                path.display(),
                self.duplicates
            ));
        }
        lines
    }
}

/// `DIR/results.jsonl`: one JSON line per trial, appended with write, flush and `sync_all` before
/// [`ResultsStore::append`] returns, so that an acknowledged result survives a crash; a trial's
/// result is written at most once.
pub struct ResultsStore {
    path: PathBuf,
    file: File,
    results: BTreeMap<usize, TrialResultLine>,
    sha256: Option<String>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> ResultsError + '_ {
    move |source| ResultsError::Io { path: path.to_path_buf(), source }
}

impl ResultsStore {
    /// Opens (creating `dir` and the file if needed) the results file of the experiment with file
    /// hash `sha256` (`None`: whatever experiment the file holds, e.g. for a report).
    ///
    /// Existing results are an error unless `resume`; results of another experiment are always an
    /// error. A torn last line (no trailing newline, or not a result) is cut off, after being
    /// copied to [`TORN_FILE`], and reported, so its trial runs again.
    pub fn open(dir: &Path, sha256: Option<&str>, resume: bool) -> Result<(Self, OpenReport), ResultsError> {
        fs::create_dir_all(dir).map_err(io(dir))?;
        let path = super::RunDir::new(dir).results();
        let existed = path.exists();
        let file = OpenOptions::new().read(true).append(true).create(true).open(&path).map_err(io(&path))?;
        lock_exclusive(&file, &path)?;
        if !existed {
            // The new directory entry must survive a crash too.
            file.sync_all().map_err(io(&path))?;
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        let bytes = fs::read(&path).map_err(io(&path))?;
        let mut report = OpenReport::default();
        let mut results = BTreeMap::new();
        let mut expected = sha256.map(str::to_string);

        let mut complete_len = 0usize;
        let mut offset = 0usize;
        let mut line_no = 0usize;
        while offset < bytes.len() {
            line_no += 1;
            let (end, has_newline) = match bytes[offset..].iter().position(|&b| b == b'\n') {
                Some(p) => (offset + p, true),
                None => (bytes.len(), false),
            };
            let raw = &bytes[offset..end];
            let next = if has_newline { end + 1 } else { end };
            let is_last = next >= bytes.len();
            if raw.iter().all(|b| b.is_ascii_whitespace()) && has_newline {
                offset = next;
                complete_len = next;
                continue;
            }
            let parsed = std::str::from_utf8(raw)
                .map_err(|e| e.to_string())
                .and_then(|s| serde_json::from_str::<TrialResultLine>(s).map_err(|e| e.to_string()));
            match parsed {
                Ok(line) if has_newline => {
                    match &expected {
                        Some(e) if *e != line.experiment_sha256 => {
                            return Err(ResultsError::OtherExperiment {
                                path,
                                line: line_no,
                                found: line.experiment_sha256,
                                expected: e.clone(),
                            });
                        }
                        None => expected = Some(line.experiment_sha256.clone()),
                        _ => {}
                    }
                    match results.entry(line.index) {
                        std::collections::btree_map::Entry::Occupied(_) => report.duplicates.push(line.index),
                        std::collections::btree_map::Entry::Vacant(slot) => {
                            slot.insert(line);
                        }
                    }
                    complete_len = next;
                }
                Ok(_) | Err(_) if is_last => {
                    report.torn_tail = Some(TornTail {
                        line: line_no,
                        bytes: bytes.len() - offset,
                        saved_to: dir.join(TORN_FILE),
                    });
                }
                Ok(_) => unreachable!("a line without a newline is the last"),
                Err(message) => return Err(ResultsError::Corrupt { path, line: line_no, message }),
            }
            offset = next;
        }
        if !results.is_empty() && !resume && sha256.is_some() {
            return Err(ResultsError::AlreadyExists { path, count: results.len() });
        }
        if report.torn_tail.is_some() {
            let torn_path = dir.join(TORN_FILE);
            let mut torn =
                OpenOptions::new().append(true).create(true).open(&torn_path).map_err(io(&torn_path))?;
            torn.write_all(&bytes[complete_len..]).map_err(io(&torn_path))?;
            torn.write_all(b"\n").map_err(io(&torn_path))?;
            torn.sync_all().map_err(io(&torn_path))?;
            file.set_len(complete_len as u64).map_err(io(&path))?;
            file.sync_all().map_err(io(&path))?;
        }
        let store = Self { path, file, results, sha256: expected };
        Ok((store, report))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The results so far, by trial index.
    pub fn results(&self) -> &BTreeMap<usize, TrialResultLine> {
        &self.results
    }

    pub fn contains(&self, index: usize) -> bool {
        self.results.contains_key(&index)
    }

    /// Appends `line` durably; returns `false` (and writes nothing) if its trial already has a
    /// result. A line of another experiment than the file's is an error.
    pub fn append(&mut self, line: TrialResultLine) -> Result<bool, ResultsError> {
        if self.results.contains_key(&line.index) {
            return Ok(false);
        }
        match &self.sha256 {
            Some(e) if *e != line.experiment_sha256 => {
                return Err(ResultsError::OtherExperiment {
                    path: self.path.clone(),
                    line: self.results.len() + 1,
                    found: line.experiment_sha256,
                    expected: e.clone(),
                });
            }
            None => self.sha256 = Some(line.experiment_sha256.clone()),
            _ => {}
        }
        let mut text = serde_json::to_string(&line)
            .map_err(|e| ResultsError::Encode { index: line.index, message: e.to_string() })?;
        text.push('\n');
        let path = self.path.clone();
        self.file.write_all(text.as_bytes()).map_err(io(&path))?;
        self.file.flush().map_err(io(&path))?;
        self.file.sync_all().map_err(io(&path))?;
        self.results.insert(line.index, line);
        Ok(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::result_line::ResultStatus;

    fn line(index: usize, sha: &str) -> TrialResultLine {
        TrialResultLine {
            index,
            key: format!("cave/closest/seed{index}"),
            world: "cave".into(),
            strategy: "closest".into(),
            strategy_kind: crate::strategy::StrategyKind::Closest,
            seed: index as u64,
            sweep: vec![],
            status: ResultStatus::Ok,
            reason: None,
            attempts: 1,
            experiment: "t".into(),
            experiment_sha256: sha.into(),
            program_version: "test".into(),
            parameters: serde_json::Value::Null,
            summary: None,
            peak_rss_kib: None,
            trial_dir: None,
            reproduce: "explore run".into(),
            recorded_unix_s: None,
        }
    }

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("explore-store-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn appends_reopens_and_refuses_duplicates_and_other_experiments() {
        let d = temp_dir("basic");
        let (mut s, r) = ResultsStore::open(&d, Some("aa"), false).unwrap();
        assert_eq!(r, OpenReport::default());
        assert!(s.append(line(0, "aa")).unwrap());
        assert!(s.append(line(1, "aa")).unwrap());
        assert!(!s.append(line(1, "aa")).unwrap(), "a trial's result is written once");
        assert!(s.append(line(2, "bb")).is_err());
        drop(s);
        assert!(matches!(ResultsStore::open(&d, Some("aa"), false), Err(ResultsError::AlreadyExists { .. })));
        {
            let (_held, _) = ResultsStore::open(&d, Some("aa"), true).unwrap();
            assert!(matches!(ResultsStore::open(&d, Some("aa"), true), Err(ResultsError::Locked { .. })));
            assert_eq!(read_results(&d).unwrap().len(), 2, "readable while locked");
        }
        let e = ResultsStore::open(&d, Some("cc"), true).err().unwrap().to_string();
        assert!(e.contains("another experiment"), "{e}");
        let (s, _) = ResultsStore::open(&d, Some("aa"), true).unwrap();
        assert_eq!(s.results().keys().copied().collect::<Vec<_>>(), vec![0, 1]);
        let _ = fs::remove_dir_all(&d);
    }

    #[test]
    fn torn_last_line_is_cut_off_and_kept_aside() {
        let d = temp_dir("torn");
        let (mut s, _) = ResultsStore::open(&d, Some("aa"), false).unwrap();
        s.append(line(0, "aa")).unwrap();
        drop(s);
        let full = serde_json::to_string(&line(1, "aa")).unwrap();
        let mut f = OpenOptions::new().append(true).open(d.join(RESULTS_FILE)).unwrap();
        f.write_all(&full.as_bytes()[..full.len() / 2]).unwrap();
        drop(f);
        let (mut s, r) = ResultsStore::open(&d, Some("aa"), true).unwrap();
        let torn = r.torn_tail.expect("torn tail reported");
        assert_eq!(torn.line, 2);
        assert_eq!(s.results().len(), 1);
        assert!(fs::read_to_string(d.join(TORN_FILE)).unwrap().starts_with(&full[..10]));
        s.append(line(1, "aa")).unwrap();
        drop(s);
        let (s, r) = ResultsStore::open(&d, Some("aa"), true).unwrap();
        assert_eq!(r.torn_tail, None);
        assert_eq!(s.results().len(), 2);
        drop(s);
        // A bad line that is not the last one is not silently dropped.
        let mut f = OpenOptions::new().append(true).open(d.join(RESULTS_FILE)).unwrap();
        f.write_all(b"garbage\n").unwrap();
        f.write_all(format!("{}\n", serde_json::to_string(&line(2, "aa")).unwrap()).as_bytes()).unwrap();
        drop(f);
        assert!(matches!(
            ResultsStore::open(&d, Some("aa"), true),
            Err(ResultsError::Corrupt { line: 3, .. })
        ));
        let _ = fs::remove_dir_all(&d);
    }
}
