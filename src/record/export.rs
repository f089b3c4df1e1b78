//! `lunar-targetd export`: a session rewritten with Foxglove's well-known schemas (the
//! `foxglove` SDK) into an MCAP file Foxglove opens: the recording's messages in order through
//! [`FoxgloveView`], whose channels are the live view's. Log times are the recorded ones.

use std::path::Path;

use super::RecordError;
pub use super::foxglove_view::ExportReport;
use super::foxglove_view::FoxgloveView;
use super::replay::Recording;
use crate::astro::ephemeris::KernelSet;
use crate::picture::ephemeris::coast_panels;

/// Writes `out`; with `pictures`, also one SVG per drawn request there (`<request id>.svg`, the
/// three panels of `lunar-target tli --plot`), whose paths the report lists.
pub fn export(recording: &Recording, out: &Path, pictures: Option<&Path>) -> Result<ExportReport, RecordError> {
    let ctx = foxglove::Context::new();
    let writer = ctx.mcap_writer().create_new_buffered_file(out).map_err(|e| RecordError::Mcap(e.to_string()))?;
    let ephemeris = KernelSet::embedded_de421();
    let mut view = FoxgloveView::new(&ctx, ephemeris.clone())?;
    if pictures.is_some() {
        view.keep_coasts();
    }
    for m in &recording.messages {
        view.observe(&m.topic, m.log_time, &m.data);
    }
    writer.close().map_err(|e| RecordError::Mcap(e.to_string()))?;
    let mut report = view.report;
    if let (Some(dir), Some(coasts)) = (pictures, view.coasts) {
        std::fs::create_dir_all(dir).map_err(|e| RecordError::io(dir, e))?;
        for (id, coast) in &coasts {
            let svg = coast_panels(ephemeris.as_ref(), coast).map_err(|e| RecordError::Invalid(e.to_string()))?;
            // A solved request's id passed validation (A-Z a-z 0-9 _ - .), but the file is
            // somebody's recording: a name, never a path.
            let name: String =
                id.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '_' | '-') { c } else { '_' }).collect();
            let path = dir.join(format!("{name}.svg"));
            std::fs::write(&path, svg).map_err(|e| RecordError::io(&path, e))?;
            report.pictures.push(path);
        }
    }
    Ok(report)
}
