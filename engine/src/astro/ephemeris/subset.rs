//! Writes a small kernel set holding only what the engine needs, over a chosen span: the SPK
//! segments of the Sun, the Earth–Moon barycentre, the Earth and the Moon, and the lunar PA
//! libration segment. Coefficients are copied bit for bit, so the subset answers exactly as the
//! full kernels do inside its span.

use super::daf::{Daf, DafError, Summary, write_daf};
use super::kernels::{read_pck, read_spk};
use crate::astro::Body;

/// NAIF ids of the SPK targets the engine reads.
pub const ENGINE_SPK_TARGETS: [i32; 4] = [10, 3, 399, 301];

/// Subset of an SPK: `targets` only, records overlapping `[from_s, to_s]`.
pub fn subset_spk(src: &Daf, targets: &[i32], from_s: f64, to_s: f64, provenance: &str) -> Result<Vec<u8>, DafError> {
    let segments = read_spk(src)?;
    let mut arrays = Vec::new();
    for seg in segments.iter().filter(|s| targets.contains(&s.target)) {
        if let Some((start, end, words)) = seg.data.subset(from_s, to_s) {
            let summary = Summary {
                doubles: vec![start, end],
                ints: vec![seg.target, seg.center, seg.frame, 2, 0, 0],
                name: seg.name.clone(),
            };
            arrays.push((summary, words));
        }
    }
    if arrays.is_empty() {
        return Err(DafError::Malformed("no SPK segment overlaps the requested span".into()));
    }
    let comment = format!(
        "Subset of {:?} ({}) written by lunar-target ephem-subset.\nTargets (NAIF ids): {}\nSpan: {} .. {} TDB s past J2000\n{}\n",
        src.internal_name,
        src.id_word,
        targets
            .iter()
            .map(|t| Body::from_naif_id(*t).map(|b| format!("{t} {b}")).unwrap_or(t.to_string()))
            .collect::<Vec<_>>()
            .join(", "),
        from_s,
        to_s,
        provenance
    );
    write_daf("DAF/SPK", 2, 6, &src.internal_name, &comment, &arrays)
}

/// Subset of a binary PCK: every type-2 segment, records overlapping `[from_s, to_s]`.
pub fn subset_pck(src: &Daf, from_s: f64, to_s: f64, provenance: &str) -> Result<Vec<u8>, DafError> {
    let segments = read_pck(src)?;
    let mut arrays = Vec::new();
    for seg in &segments {
        if let Some((start, end, words)) = seg.data.subset(from_s, to_s) {
            let summary = Summary {
                doubles: vec![start, end],
                ints: vec![seg.body_frame, seg.base_frame, 2, 0, 0],
                name: seg.name.clone(),
            };
            arrays.push((summary, words));
        }
    }
    if arrays.is_empty() {
        return Err(DafError::Malformed("no PCK segment overlaps the requested span".into()));
    }
    let comment = format!(
        "Subset of {:?} ({}) written by lunar-target ephem-subset.\nSpan: {} .. {} TDB s past J2000\n{}\n",
        src.internal_name, src.id_word, from_s, to_s, provenance
    );
    write_daf("DAF/PCK", 2, 5, &src.internal_name, &comment, &arrays)
}
