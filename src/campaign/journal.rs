//! A shard's journal: each finished run's row appended, one JSON line, and synced to disk as the
//! run finishes, so that a campaign killed or signalled keeps every run it finished and
//! `--resume` flies only the others.
//!
//! The file (`shards/shard-K-of-N.rows`) starts with a head line naming the campaign's inputs
//! (their fingerprint) and the shard; then one [`RunRow`] per line. A line is only counted once
//! its newline is on disk: a crash in the middle of one leaves a torn last line, which reading
//! drops (and cuts off) as a run not finished. Once the shard's file is written the journal is
//! removed.

use std::fs::{File, OpenOptions};
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::summary::RunRow;
use super::{CampaignError, Shard};

/// The most a journal may hold: a row is well under 64 KiB, a campaign at most
/// [`super::MAX_RUNS`] runs.
pub const MAX_JOURNAL_BYTES: u64 = 64 << 30;

/// The journal's first line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Head {
    /// The inputs' fingerprint.
    fingerprint: String,
    /// The shard it journals.
    shard: Shard,
}

/// Path of shard `s`'s journal in campaign directory `dir`.
pub fn journal_path(dir: &Path, s: Shard) -> PathBuf {
    dir.join("shards")
        .join(format!("shard-{}-of-{}.rows", s.k, s.n))
}

fn write_err(path: &Path, what: &str, e: impl core::fmt::Display) -> CampaignError {
    CampaignError {
        write: true,
        file: path.display().to_string(),
        field: String::new(),
        reason: format!("cannot {what}: {e}"),
    }
}

fn bad(path: &Path, reason: String) -> CampaignError {
    CampaignError {
        write: false,
        file: path.display().to_string(),
        field: String::new(),
        reason,
    }
}

/// An open journal, appended to as runs finish.
pub struct Journal {
    path: PathBuf,
    file: File,
}

impl Journal {
    /// Starts a new journal for `shard` at `path` (replacing any), its head line on disk.
    pub fn create(path: &Path, fingerprint: &str, shard: Shard) -> Result<Journal, CampaignError> {
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d).map_err(|e| write_err(d, "create the directory", e))?;
        }
        let file = File::create(path).map_err(|e| write_err(path, "create", e))?;
        let mut j = Journal {
            path: path.to_path_buf(),
            file,
        };
        let head = Head {
            fingerprint: fingerprint.to_string(),
            shard,
        };
        let line = serde_json::to_string(&head).map_err(|e| write_err(path, "encode", e))?;
        j.line(&line)?;
        Ok(j)
    }

    /// Opens an existing journal to append to, after [`read`] has cut off any torn line.
    pub fn append(path: &Path) -> Result<Journal, CampaignError> {
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| write_err(path, "open to append", e))?;
        Ok(Journal {
            path: path.to_path_buf(),
            file,
        })
    }

    fn line(&mut self, line: &str) -> Result<(), CampaignError> {
        let mut bytes = Vec::with_capacity(line.len() + 1);
        bytes.extend_from_slice(line.as_bytes());
        bytes.push(b'\n');
        self.file
            .write_all(&bytes)
            .and_then(|_| self.file.sync_data())
            .map_err(|e| write_err(&self.path, "write", e))
    }

    /// Appends a finished run's row and syncs it to disk.
    pub fn push(&mut self, row: &RunRow) -> Result<(), CampaignError> {
        let line = serde_json::to_string(row).map_err(|e| write_err(&self.path, "encode", e))?;
        self.line(&line)
    }
}

/// The rows of the journal at `path`, if there is one: its head checked against `fingerprint`
/// and `shard`, a torn last line (a crash in the middle of writing it) cut off the file. A
/// whole line that is not a row is damage or an edit, and an error.
pub fn read(
    path: &Path,
    fingerprint: &str,
    shard: Shard,
) -> Result<Option<Vec<RunRow>>, CampaignError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(bad(path, format!("cannot read: {e}"))),
    };
    if !meta.is_file() {
        return Err(bad(path, "is not a regular file".into()));
    }
    let bytes = super::read_bounded(path, MAX_JOURNAL_BYTES).map_err(|r| bad(path, r))?;
    let whole = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    let mut lines = bytes[..whole].split(|b| *b == b'\n');
    let head: Head = match lines.next() {
        Some(l) if !l.is_empty() => serde_json::from_slice(l)
            .map_err(|e| bad(path, format!("line 1 is not a journal's head: {e}")))?,
        // Not even the head made it to disk: nothing was journaled.
        _ => return Ok(Some(Vec::new())),
    };
    if head.fingerprint != fingerprint {
        return Err(bad(
            path,
            "is another campaign's journal (its inputs' fingerprint differs)".into(),
        ));
    }
    if head.shard != shard {
        return Err(bad(
            path,
            format!("journals shard {}, not {shard}", head.shard),
        ));
    }
    let mut rows = Vec::new();
    for (i, l) in lines.enumerate() {
        if l.is_empty() {
            continue;
        }
        let row: RunRow = serde_json::from_slice(l)
            .map_err(|e| bad(path, format!("line {} is not a run's row: {e}", i + 2)))?;
        rows.push(row);
    }
    if whole < bytes.len() {
        let f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| write_err(path, "open to cut its torn line", e))?;
        f.set_len(whole as u64)
            .and_then(|_| f.sync_data())
            .map_err(|e| write_err(path, "cut its torn line", e))?;
    }
    Ok(Some(rows))
}
