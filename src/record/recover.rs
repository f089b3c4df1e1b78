//! Recovery of a `.part` left by a crash: every complete message (up to the last chunk that
//! reached the disk) is copied into a new, valid MCAP file with the same channels, metadata and
//! attachments.

use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::Path;

use super::RecordError;

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RecoveryReport {
    pub messages: usize,
    pub channels: usize,
    /// Why reading stopped (the torn end of the file), if it did before the end.
    pub stopped_at: Option<String>,
}

pub fn recover(part: &Path, out: &Path) -> Result<RecoveryReport, RecordError> {
    let bytes = std::fs::read(part).map_err(|e| RecordError::io(part, e))?;
    let file = std::fs::File::create(out).map_err(|e| RecordError::io(out, e))?;
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .profile("lunar-targetd")
        .library(concat!("lunar-targetd ", env!("CARGO_PKG_VERSION"), " (recovered)"))
        .create(BufWriter::new(file))?;

    // Metadata and attachments live outside chunks: copy every complete one.
    let options = enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic);
    let mut stopped_at = None;
    for record in mcap::read::LinearReader::new_with_options(&bytes, options)? {
        match record {
            Ok(mcap::records::Record::Metadata(m)) => writer.write_metadata(&m)?,
            Ok(mcap::records::Record::Attachment { header, data, .. }) => writer.attach(&mcap::Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                data,
            })?,
            Ok(_) => {}
            Err(e) => {
                stopped_at = Some(e.to_string());
                break;
            }
        }
    }
    let mut channel_ids: HashMap<u16, u16> = HashMap::new();
    let mut messages = 0usize;
    for m in mcap::MessageStream::new_with_options(&bytes, options)? {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                stopped_at.get_or_insert(e.to_string());
                break;
            }
        };
        let id = match channel_ids.get(&m.channel.id) {
            Some(id) => *id,
            None => {
                let schema_id = match &m.channel.schema {
                    Some(s) => writer.add_schema(&s.name, &s.encoding, &s.data)?,
                    None => 0,
                };
                let id = writer.add_channel(
                    schema_id,
                    &m.channel.topic,
                    &m.channel.message_encoding,
                    &m.channel.metadata.clone().into_iter().collect::<BTreeMap<_, _>>(),
                )?;
                channel_ids.insert(m.channel.id, id);
                id
            }
        };
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        writer.write_to_known_channel(&header, &m.data)?;
        messages += 1;
    }
    writer.finish()?;
    Ok(RecoveryReport { messages, channels: channel_ids.len(), stopped_at })
}
