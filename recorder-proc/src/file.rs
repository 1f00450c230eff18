//! The MCAP file: zstd-compressed chunks, message indexes and a summary (so readers seek), the
//! channels of [`Channel::ALL`], and one metadata record `run`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use crate::channels::Channel;

/// Chunks of this many bytes before compression: large enough for zstd to find the repetition
/// between ticks, small enough that a reader seeking to a tick decompresses little.
const CHUNK_BYTES: u64 = 4 * 1024 * 1024;
/// zstd level: 3 is zstd's own default, the best size per CPU second for JSON here.
const ZSTD_LEVEL: u32 = 3;

/// Why the file could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {reason}")]
pub struct FileError {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// An MCAP file being written.
pub struct McapFile {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    ids: BTreeMap<Channel, u16>,
    sequence: BTreeMap<Channel, u32>,
    written: u64,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapFile")
            .field("path", &self.path)
            .field("written", &self.written)
            .finish()
    }
}

impl McapFile {
    /// Creates the file with every channel and the metadata record `run`.
    pub fn create(path: &Path, run: &BTreeMap<String, String>) -> Result<Self, FileError> {
        let err = |e: &dyn std::fmt::Display| FileError {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!("swarm recorder {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| err(&e))?;
        let mut ids = BTreeMap::new();
        for channel in Channel::ALL {
            let schema = channel.schema();
            let schema_id = writer
                .add_schema(&schema.name, schema.encoding, &schema.data)
                .map_err(|e| err(&e))?;
            let id = writer
                .add_channel(
                    schema_id,
                    channel.topic(),
                    channel.message_encoding(),
                    &BTreeMap::new(),
                )
                .map_err(|e| err(&e))?;
            ids.insert(channel, id);
        }
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "run".into(),
                metadata: run.clone(),
            })
            .map_err(|e| err(&e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            ids,
            sequence: BTreeMap::new(),
            written: 0,
        })
    }

    /// Writes one message: logged at `log_ns` (simulated time), published at `publish_ns`
    /// (the sender's `CLOCK_MONOTONIC` stamp).
    pub fn write(
        &mut self,
        channel: Channel,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), FileError> {
        let Some(&channel_id) = self.ids.get(&channel) else {
            return Ok(());
        };
        let sequence = self.sequence.entry(channel).or_default();
        *sequence += 1;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: *sequence,
                    log_time: log_ns,
                    publish_time: publish_ns,
                },
                data,
            )
            .map_err(|e| FileError {
                path: self.path.clone(),
                reason: e.to_string(),
            })?;
        self.written += 1;
        Ok(())
    }

    /// Writes the summary and closes the file. Returns the messages written and the file's size.
    pub fn finish(mut self) -> Result<(u64, u64), FileError> {
        let err = |path: &Path, e: &dyn std::fmt::Display| FileError {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        self.writer.finish().map_err(|e| err(&self.path, &e))?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| err(&self.path, &e.error()))?;
        file.sync_all().map_err(|e| err(&self.path, &e))?;
        let bytes = file.metadata().map_err(|e| err(&self.path, &e))?.len();
        Ok((self.written, bytes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_has_its_channels_metadata_and_messages() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.mcap");
        let run = BTreeMap::from([("seed".to_string(), "7".to_string())]);
        let mut f = McapFile::create(&path, &run).unwrap();
        f.write(Channel::Report, 500, 123, b"{}").unwrap();
        f.write(Channel::Report, 1000, 124, b"{}").unwrap();
        let (written, bytes) = f.finish().unwrap();
        assert_eq!(written, 2);
        let data = std::fs::read(&path).unwrap();
        assert_eq!(bytes, data.len() as u64);
        let summary = mcap::Summary::read(&data).unwrap().unwrap();
        assert_eq!(summary.channels.len(), Channel::ALL.len());
        assert_eq!(summary.stats.unwrap().message_count, 2);
        let messages: Vec<_> = mcap::MessageStream::new(&data)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages[1].log_time, 1000);
        assert_eq!(messages[1].publish_time, 124);
        assert_eq!(messages[0].channel.topic, "/bus/report");
    }
}
