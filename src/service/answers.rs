//! The answered-request journal: what lets a restarted daemon answer a resent request id
//! DUPLICATE with its original result instead of solving (and burning) it again.
//!
//! Every final answer (result, and burn when there is one) is appended here and synced to disk
//! *before* it is published. A crash between the two loses the publication, not the memory of
//! it: the resent id gets DUPLICATE and the stored result, and its burn command is never sent.
//! A burn goes out at most once per request id, across restarts.
//!
//! Format: frames of `u32 LE body length`, `u64 LE FNV-1a 64 of the body`, body = postcard of
//! [`StoredAnswer`]. Reading stops at the first torn or corrupt frame (a crash mid-append)
//! and the file is cut there, so appends go on from a clean end. When the file holds twice
//! the remembered count it is rewritten with the newest entries (temp file, sync, rename).

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// One request's final answer as published: `(key, payload)` of its result and burn.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StoredAnswer {
    pub request_id: String,
    pub outputs: Vec<(String, Vec<u8>)>,
}

#[derive(Debug, thiserror::Error)]
#[error("answer journal {path}: {source}")]
pub struct JournalError {
    path: String,
    source: std::io::Error,
}

/// A frame larger than this is corrupt (answers are a few hundred bytes).
const MAX_FRAME_BYTES: usize = 1 << 20;
const FRAME_HEADER_BYTES: usize = 12;

pub struct AnswerJournal {
    path: PathBuf,
    file: File,
    /// Entries in the file, and how many of the newest are remembered.
    entries_in_file: usize,
    remembered: usize,
    /// The newest `remembered` entries, for compaction.
    recent: std::collections::VecDeque<StoredAnswer>,
}

impl AnswerJournal {
    /// Opens (or creates) the journal and returns the newest `remembered` answers in it, oldest
    /// first.
    pub fn open(path: &Path, remembered: usize) -> Result<(Self, Vec<StoredAnswer>), JournalError> {
        let err = |source| JournalError { path: path.display().to_string(), source };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(err)?;
        }
        let mut bytes = Vec::new();
        match File::open(path) {
            Ok(mut f) => {
                f.read_to_end(&mut bytes).map_err(err)?;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(err(e)),
        }
        let (entries, good_len) = read_frames(&bytes);
        let file = OpenOptions::new().create(true).append(true).open(path).map_err(err)?;
        if good_len < bytes.len() {
            tracing::warn!(path = %path.display(), cut_bytes = bytes.len() - good_len, "answer journal: torn end cut");
            file.set_len(good_len as u64).map_err(err)?;
        }
        let entries_in_file = entries.len();
        let recent: std::collections::VecDeque<StoredAnswer> =
            entries.into_iter().rev().take(remembered).rev().collect();
        let restored = recent.iter().cloned().collect();
        let journal = Self { path: path.to_path_buf(), file, entries_in_file, remembered, recent };
        Ok((journal, restored))
    }

    /// Appends one answer and syncs it to disk; compacts when the file has grown to twice the
    /// remembered count.
    pub fn append(&mut self, answer: StoredAnswer) -> Result<(), JournalError> {
        let err = |source| JournalError { path: self.path.display().to_string(), source };
        let frame = frame(&answer);
        self.file.write_all(&frame).map_err(err)?;
        self.file.sync_data().map_err(err)?;
        self.entries_in_file += 1;
        self.recent.push_back(answer);
        while self.recent.len() > self.remembered {
            self.recent.pop_front();
        }
        if self.entries_in_file >= 2 * self.remembered.max(1) {
            self.compact()?;
        }
        Ok(())
    }

    fn compact(&mut self) -> Result<(), JournalError> {
        let err = |source| JournalError { path: self.path.display().to_string(), source };
        let tmp = self.path.with_extension("journal.tmp");
        {
            let mut f = File::create(&tmp).map_err(err)?;
            for a in &self.recent {
                f.write_all(&frame(a)).map_err(err)?;
            }
            f.sync_all().map_err(err)?;
        }
        std::fs::rename(&tmp, &self.path).map_err(err)?;
        self.file = OpenOptions::new().append(true).open(&self.path).map_err(err)?;
        self.entries_in_file = self.recent.len();
        Ok(())
    }
}

fn frame(answer: &StoredAnswer) -> Vec<u8> {
    // A Vec of strings and bytes always encodes.
    let body = postcard::to_stdvec(answer).unwrap_or_default();
    let mut out = Vec::with_capacity(FRAME_HEADER_BYTES + body.len());
    out.extend_from_slice(&u32::try_from(body.len()).unwrap_or(u32::MAX).to_le_bytes());
    out.extend_from_slice(&lunar_proto::codec::fnv1a64(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// The entries of every intact frame, and the byte length they cover.
fn read_frames(bytes: &[u8]) -> (Vec<StoredAnswer>, usize) {
    let mut entries = Vec::new();
    let mut at = 0usize;
    while bytes.len() - at >= FRAME_HEADER_BYTES {
        let len = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as usize;
        let mut digest = [0u8; 8];
        digest.copy_from_slice(&bytes[at + 4..at + FRAME_HEADER_BYTES]);
        let start = at + FRAME_HEADER_BYTES;
        if len > MAX_FRAME_BYTES || bytes.len() - start < len {
            break;
        }
        let body = &bytes[start..start + len];
        if lunar_proto::codec::fnv1a64(body) != u64::from_le_bytes(digest) {
            break;
        }
        match postcard::from_bytes::<StoredAnswer>(body) {
            Ok(a) => entries.push(a),
            Err(_) => break,
        }
        at = start + len;
    }
    (entries, at)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answer(i: usize) -> StoredAnswer {
        StoredAnswer { request_id: format!("r{i}"), outputs: vec![(format!("k/result/r{i}"), vec![i as u8; 40])] }
    }

    fn temp_path(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("lt-journal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir.join("answers.journal")
    }

    #[test]
    fn answers_survive_a_reopen_and_a_torn_end_is_cut() {
        let path = temp_path("torn");
        {
            let (mut j, restored) = AnswerJournal::open(&path, 10).unwrap();
            assert!(restored.is_empty());
            for i in 0..3 {
                j.append(answer(i)).unwrap();
            }
        }
        // A crash mid-append: half a frame at the end.
        let half = &frame(&answer(3))[..20];
        OpenOptions::new().append(true).open(&path).unwrap().write_all(half).unwrap();
        let (mut j, restored) = AnswerJournal::open(&path, 10).unwrap();
        assert_eq!(restored, (0..3).map(answer).collect::<Vec<_>>());
        j.append(answer(4)).unwrap();
        drop(j);
        let (_, restored) = AnswerJournal::open(&path, 10).unwrap();
        assert_eq!(restored.iter().map(|a| a.request_id.as_str()).collect::<Vec<_>>(), ["r0", "r1", "r2", "r4"]);
    }

    #[test]
    fn a_flipped_byte_ends_the_readable_part_and_compaction_keeps_the_newest() {
        let path = temp_path("compact");
        {
            let (mut j, _) = AnswerJournal::open(&path, 3).unwrap();
            for i in 0..7 {
                j.append(answer(i)).unwrap();
            }
        }
        // 7 appends with 3 remembered: compacted at 6 (to r3..r5), then r6 appended.
        let (_, restored) = AnswerJournal::open(&path, 3).unwrap();
        assert_eq!(restored.iter().map(|a| a.request_id.as_str()).collect::<Vec<_>>(), ["r4", "r5", "r6"]);
        let mut bytes = std::fs::read(&path).unwrap();
        let second_frame_body = frame(&answer(3)).len() + FRAME_HEADER_BYTES + 1;
        bytes[second_frame_body] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let (_, restored) = AnswerJournal::open(&path, 3).unwrap();
        assert_eq!(restored.iter().map(|a| a.request_id.as_str()).collect::<Vec<_>>(), ["r3"]);
    }
}
