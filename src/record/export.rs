//! `lunar-targetd export`: a session rewritten with Foxglove's well-known schemas (the
//! `foxglove` SDK) into an MCAP file Foxglove opens: the recording's messages in order through
//! [`FoxgloveView`], whose channels are the live view's. Log times are the recorded ones.

use std::path::Path;

use super::RecordError;
use super::foxglove_view::FoxgloveView;
pub use super::foxglove_view::ExportReport;
use super::replay::Recording;
use crate::astro::ephemeris::KernelSet;

pub fn export(recording: &Recording, out: &Path) -> Result<ExportReport, RecordError> {
    let ctx = foxglove::Context::new();
    let writer = ctx.mcap_writer().create_new_buffered_file(out).map_err(|e| RecordError::Mcap(e.to_string()))?;
    let mut view = FoxgloveView::new(&ctx, KernelSet::embedded_de421())?;
    for m in &recording.messages {
        view.observe(&m.topic, m.log_time, &m.data);
    }
    writer.close().map_err(|e| RecordError::Mcap(e.to_string()))?;
    Ok(view.report)
}
