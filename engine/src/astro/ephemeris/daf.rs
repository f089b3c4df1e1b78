//! NAIF Double precision Array File (DAF) container: the file record, the summary/name record
//! chain, and access to arrays by double-word address. SPK and binary PCK files are DAFs.
//!
//! Layout (NAIF "DAF Required Reading"): 1024-byte records; record 1 is the file record; the
//! summary records form a doubly linked list starting at FWARD; each summary record is followed
//! by its name record; addresses are 1-based indices of 8-byte words.

use std::path::Path;

pub const RECORD_BYTES: usize = 1024;
const WORD_BYTES: usize = 8;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DafError {
    #[error("cannot read kernel {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("malformed DAF kernel: {0}")]
    Malformed(String),
    #[error("unsupported DAF kernel: {0}")]
    Unsupported(String),
}

/// One array summary: `nd` doubles and `ni` integers, plus its name.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub doubles: Vec<f64>,
    pub ints: Vec<i32>,
    pub name: String,
}

/// A DAF file in memory.
#[derive(Clone, Debug)]
pub struct Daf {
    bytes: Vec<u8>,
    pub id_word: String,
    pub nd: usize,
    pub ni: usize,
    pub internal_name: String,
    pub little_endian: bool,
    pub summaries: Vec<Summary>,
    /// Text of the comment area (records 2 .. FWARD−1), NUL line ends turned into newlines.
    pub comment: String,
}

impl Daf {
    pub fn open(path: &Path) -> Result<Self, DafError> {
        let bytes = std::fs::read(path).map_err(|source| DafError::Io { path: path.display().to_string(), source })?;
        Self::from_bytes(bytes)
    }

    pub fn from_bytes(bytes: Vec<u8>) -> Result<Self, DafError> {
        if bytes.len() < RECORD_BYTES {
            return Err(DafError::Malformed(format!(
                "{} bytes is shorter than one {RECORD_BYTES}-byte file record",
                bytes.len()
            )));
        }
        let id_word = String::from_utf8_lossy(&bytes[0..8]).trim_end().to_string();
        if !(id_word.starts_with("DAF/") || id_word == "NAIF/DAF") {
            return Err(DafError::Malformed(format!("id word {id_word:?} is not a DAF id word")));
        }
        let format = String::from_utf8_lossy(&bytes[88..96]).to_string();
        let little_endian = match format.as_str() {
            "LTL-IEEE" => true,
            "BIG-IEEE" => false,
            other => {
                return Err(DafError::Unsupported(format!("binary format {other:?}")));
            }
        };
        // The FTP validation string catches files mangled by text-mode transfer.
        let ftp = &bytes[699..727];
        if !ftp.starts_with(b"FTPSTR:") || !ftp.ends_with(b":ENDFTP") {
            return Err(DafError::Malformed("FTP validation string missing or damaged".into()));
        }
        if ftp != FTP_STRING {
            return Err(DafError::Malformed(
                "FTP validation string altered: the file went through a text-mode transfer".into(),
            ));
        }
        let mut daf = Daf {
            bytes,
            id_word,
            nd: 0,
            ni: 0,
            internal_name: String::new(),
            little_endian,
            summaries: Vec::new(),
            comment: String::new(),
        };
        let nd = daf.i32_at(8);
        let ni = daf.i32_at(12);
        if !(0..=124).contains(&nd) || !(2..=250).contains(&ni) {
            return Err(DafError::Malformed(format!("ND = {nd}, NI = {ni} out of range")));
        }
        daf.nd = nd as usize;
        daf.ni = ni as usize;
        daf.internal_name = String::from_utf8_lossy(&daf.bytes[16..76]).trim_end().to_string();
        let fward = daf.i32_at(76);
        if fward < 2 {
            return Err(DafError::Malformed(format!("FWARD = {fward}")));
        }
        daf.comment = daf.read_comment(fward as usize);
        daf.summaries = daf.read_summaries(fward as usize)?;
        Ok(daf)
    }

    fn i32_at(&self, offset: usize) -> i32 {
        let b: [u8; 4] = self.bytes[offset..offset + 4].try_into().expect("4 bytes");
        if self.little_endian { i32::from_le_bytes(b) } else { i32::from_be_bytes(b) }
    }

    fn f64_at(&self, offset: usize) -> f64 {
        let b: [u8; 8] = self.bytes[offset..offset + 8].try_into().expect("8 bytes");
        if self.little_endian { f64::from_le_bytes(b) } else { f64::from_be_bytes(b) }
    }

    /// Words per summary.
    pub fn summary_words(&self) -> usize {
        self.nd + self.ni.div_ceil(2)
    }

    fn record_offset(&self, record: usize) -> Result<usize, DafError> {
        let offset = (record - 1) * RECORD_BYTES;
        if record == 0 || offset + RECORD_BYTES > self.bytes.len() {
            return Err(DafError::Malformed(format!(
                "record {record} lies beyond the end of the file ({} bytes)",
                self.bytes.len()
            )));
        }
        Ok(offset)
    }

    fn read_comment(&self, fward: usize) -> String {
        let end = ((fward - 1) * RECORD_BYTES).min(self.bytes.len());
        let mut text = String::new();
        // Each comment record holds 1000 characters; NUL ends a line and EOT ends the text.
        for record in 2..fward {
            let start = (record - 1) * RECORD_BYTES;
            if start + 1000 > end {
                break;
            }
            for &c in &self.bytes[start..start + 1000] {
                match c {
                    0 => text.push('\n'),
                    4 => return text,
                    c => text.push(c as char),
                }
            }
        }
        text
    }

    fn read_summaries(&self, fward: usize) -> Result<Vec<Summary>, DafError> {
        let ss = self.summary_words();
        let per_record = (RECORD_BYTES / WORD_BYTES - 3) / ss;
        let name_chars = ss * WORD_BYTES;
        let mut out = Vec::new();
        let mut record = fward;
        let mut visited = 0usize;
        while record != 0 {
            visited += 1;
            if visited > self.bytes.len() / RECORD_BYTES {
                return Err(DafError::Malformed("summary record chain loops".into()));
            }
            let off = self.record_offset(record)?;
            let name_off = self.record_offset(record + 1)?;
            let next = self.f64_at(off);
            let nsum = self.f64_at(off + 16);
            if !(next >= 0.0 && next.fract() == 0.0 && nsum >= 0.0 && nsum.fract() == 0.0) {
                return Err(DafError::Malformed(format!(
                    "summary record {record} has control words NEXT = {next}, NSUM = {nsum}"
                )));
            }
            let nsum = nsum as usize;
            if nsum > per_record {
                return Err(DafError::Malformed(format!(
                    "summary record {record} claims {nsum} summaries; at most {per_record} fit"
                )));
            }
            for i in 0..nsum {
                let s_off = off + 24 + i * ss * WORD_BYTES;
                let doubles = (0..self.nd).map(|k| self.f64_at(s_off + k * 8)).collect();
                let i_off = s_off + self.nd * 8;
                let ints = (0..self.ni).map(|k| self.i32_at(i_off + k * 4)).collect();
                let n_off = name_off + i * name_chars;
                let name = String::from_utf8_lossy(&self.bytes[n_off..n_off + name_chars])
                    .trim_end_matches([' ', '\0'])
                    .to_string();
                out.push(Summary { doubles, ints, name });
            }
            record = next as usize;
        }
        Ok(out)
    }

    /// The doubles at 1-based word addresses `begin..=end`.
    pub fn words(&self, begin: i32, end: i32) -> Result<Vec<f64>, DafError> {
        if begin < 1 || end < begin {
            return Err(DafError::Malformed(format!("array address range {begin}..{end}")));
        }
        let start = (begin as usize - 1) * WORD_BYTES;
        let stop = end as usize * WORD_BYTES;
        if stop > self.bytes.len() {
            return Err(DafError::Malformed(format!("array at words {begin}..{end} runs past the end of the file")));
        }
        Ok((start..stop).step_by(WORD_BYTES).map(|o| self.f64_at(o)).collect())
    }
}

/// The FTP validation string every DAF carries at byte 699 of its file record.
pub const FTP_STRING: &[u8; 28] = b"FTPSTR:\r:\n:\r\n:\r\x00:\x81:\x10\xce:ENDFTP";

/// Writes a little-endian DAF with the given summaries and arrays (each array's summary gets
/// its begin/end addresses filled in as the last two integers).
pub fn write_daf(
    id_word: &str,
    nd: usize,
    ni: usize,
    internal_name: &str,
    comment: &str,
    arrays: &[(Summary, Vec<f64>)],
) -> Result<Vec<u8>, DafError> {
    let ss = nd + ni.div_ceil(2);
    let per_record = (RECORD_BYTES / WORD_BYTES - 3) / ss;
    if arrays.len() > per_record {
        return Err(DafError::Unsupported(format!(
            "{} arrays; this writer puts at most {per_record} in its one summary record",
            arrays.len()
        )));
    }
    // Comment records: 1000 characters each, lines ended by NUL, text ended by EOT.
    let mut comment_bytes: Vec<u8> = comment.bytes().map(|c| if c == b'\n' { 0 } else { c }).collect();
    comment_bytes.push(4);
    let comment_records = comment_bytes.len().div_ceil(1000);
    let summary_record = 2 + comment_records;
    let first_data_word = (summary_record + 1) * (RECORD_BYTES / WORD_BYTES) + 1;

    let mut out = vec![0u8; RECORD_BYTES * (summary_record + 1)];
    // File record.
    let mut id = [b' '; 8];
    id[..id_word.len().min(8)].copy_from_slice(&id_word.as_bytes()[..id_word.len().min(8)]);
    out[0..8].copy_from_slice(&id);
    out[8..12].copy_from_slice(&(nd as i32).to_le_bytes());
    out[12..16].copy_from_slice(&(ni as i32).to_le_bytes());
    let mut ifn = [b' '; 60];
    let n = internal_name.len().min(60);
    ifn[..n].copy_from_slice(&internal_name.as_bytes()[..n]);
    out[16..76].copy_from_slice(&ifn);
    out[76..80].copy_from_slice(&(summary_record as i32).to_le_bytes());
    out[80..84].copy_from_slice(&(summary_record as i32).to_le_bytes());
    out[88..96].copy_from_slice(b"LTL-IEEE");
    out[699..727].copy_from_slice(FTP_STRING);
    // Comment area.
    for (i, chunk) in comment_bytes.chunks(1000).enumerate() {
        let off = (1 + i) * RECORD_BYTES;
        out[off..off + chunk.len()].copy_from_slice(chunk);
    }
    // Data follows the summary and name records.
    let mut data: Vec<u8> = Vec::new();
    let mut word = first_data_word;
    let s_off = (summary_record - 1) * RECORD_BYTES;
    let n_off = summary_record * RECORD_BYTES;
    out[s_off..s_off + 8].copy_from_slice(&0f64.to_le_bytes());
    out[s_off + 8..s_off + 16].copy_from_slice(&0f64.to_le_bytes());
    out[s_off + 16..s_off + 24].copy_from_slice(&(arrays.len() as f64).to_le_bytes());
    for (i, (summary, words)) in arrays.iter().enumerate() {
        if summary.doubles.len() != nd || summary.ints.len() != ni {
            return Err(DafError::Malformed("summary shape does not match ND/NI".into()));
        }
        let begin = word as i32;
        let end = (word + words.len() - 1) as i32;
        let mut ints = summary.ints.clone();
        ints[ni - 2] = begin;
        ints[ni - 1] = end;
        let base = s_off + 24 + i * ss * WORD_BYTES;
        for (k, d) in summary.doubles.iter().enumerate() {
            out[base + 8 * k..base + 8 * k + 8].copy_from_slice(&d.to_le_bytes());
        }
        for (k, v) in ints.iter().enumerate() {
            let o = base + 8 * nd + 4 * k;
            out[o..o + 4].copy_from_slice(&v.to_le_bytes());
        }
        let name_base = n_off + i * ss * WORD_BYTES;
        let mut name = vec![b' '; ss * WORD_BYTES];
        let nl = summary.name.len().min(name.len());
        name[..nl].copy_from_slice(&summary.name.as_bytes()[..nl]);
        out[name_base..name_base + name.len()].copy_from_slice(&name);
        for w in words {
            data.extend_from_slice(&w.to_le_bytes());
        }
        word += words.len();
    }
    out.extend_from_slice(&data);
    // FREE: the first free address; pad to whole records.
    out[84..88].copy_from_slice(&(word as i32).to_le_bytes());
    let padded = out.len().div_ceil(RECORD_BYTES) * RECORD_BYTES;
    out.resize(padded, 0);
    Ok(out)
}
