//! Writing `sensor_msgs/msg/Imu` messages to the topics of an MCAP file (zstd chunks, with
//! the `ros2msg` schema record and `cdr` channels, so that rosbag2, Foxglove, rerun and
//! `mcap-ros2-support` read it), atomically: the file appears whole or not at all.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use mcap::records::MessageHeader;

use super::BagError;
use super::cdr::{IMU_SCHEMA, IMU_TYPE, ImuMessage, encode_imu};
use crate::atomic::AtomicFile;

/// How a bag's chunks are compressed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BagCompression {
    /// zstd (the MCAP writers' default, rosbag2's too).
    #[default]
    Zstd,
    /// lz4 (faster to read, larger).
    Lz4,
    /// None (the largest, the fastest to read).
    None,
}

impl std::str::FromStr for BagCompression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            "none" => Ok(Self::None),
            other => Err(format!("`{other}`: expected zstd, lz4 or none")),
        }
    }
}

/// Writes Imu messages to a fixed set of topics.
pub struct ImuBagWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Vec<u16>,
    sequence: Vec<u32>,
    payload: Vec<u8>,
    path: String,
}

impl<W: Write + Seek> ImuBagWriter<W> {
    /// A bag on `w` with one `sensor_msgs/msg/Imu` channel per topic, its chunks compressed
    /// by `compression`; `path` names it in errors.
    pub fn new(
        w: W,
        topics: &[&str],
        compression: BagCompression,
        path: &str,
    ) -> Result<Self, BagError> {
        Self::with_chunk_bytes(w, topics, compression, None, path)
    }

    /// As [`ImuBagWriter::new`], with chunks of about `chunk_bytes` uncompressed (the `mcap`
    /// writer's default for `None`): smaller chunks for a reader to check its batching, larger
    /// ones for a better compression.
    pub fn with_chunk_bytes(
        w: W,
        topics: &[&str],
        compression: BagCompression,
        chunk_bytes: Option<u64>,
        path: &str,
    ) -> Result<Self, BagError> {
        let error = |e: mcap::McapError| BagError::Write {
            path: path.into(),
            what: e.to_string(),
        };
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("raig ", env!("CARGO_PKG_VERSION")))
            .compression(match compression {
                BagCompression::Zstd => Some(mcap::Compression::Zstd),
                BagCompression::Lz4 => Some(mcap::Compression::Lz4),
                BagCompression::None => None,
            });
        let options = match chunk_bytes {
            Some(bytes) => options.chunk_size(Some(bytes)),
            None => options,
        };
        let mut writer = mcap::Writer::with_options(w, options).map_err(error)?;
        let schema = writer
            .add_schema(IMU_TYPE, "ros2msg", IMU_SCHEMA.as_bytes())
            .map_err(error)?;
        let channels = topics
            .iter()
            .map(|t| writer.add_channel(schema, t, "cdr", &BTreeMap::new()))
            .collect::<Result<Vec<u16>, _>>()
            .map_err(error)?;
        Ok(ImuBagWriter {
            writer,
            sequence: vec![0; channels.len()],
            channels,
            payload: Vec::new(),
            path: path.into(),
        })
    }

    /// Write `m` on topic `topic` (its index in `new`'s topics), logged and published at its
    /// stamp.
    pub fn write(&mut self, topic: usize, m: &ImuMessage) -> Result<(), BagError> {
        let error = |what: String| BagError::Write {
            path: self.path.clone(),
            what,
        };
        let time = u64::try_from(m.stamp_ns).map_err(|_| {
            error(format!(
                "stamp {} ns is before 1970: an MCAP log time cannot hold it",
                m.stamp_ns
            ))
        })?;
        encode_imu(m, &mut self.payload).map_err(|e| error(e.to_string()))?;
        let header = MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence[topic],
            log_time: time,
            publish_time: time,
        };
        self.sequence[topic] = self.sequence[topic].wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &self.payload)
            .map_err(|e| error(e.to_string()))
    }

    /// Write the summary and end the file.
    pub fn finish(mut self) -> Result<W, BagError> {
        self.writer.finish().map_err(|e| BagError::Write {
            path: self.path.clone(),
            what: e.to_string(),
        })?;
        Ok(self.writer.into_inner())
    }
}

/// Write a bag at `path` (atomically) with `topics`, its messages made by `fill`, which gets
/// the writer.
pub fn write_imu_bag(
    path: &Path,
    topics: &[&str],
    compression: BagCompression,
    fill: impl FnOnce(&mut ImuBagWriter<BufWriter<&mut std::fs::File>>) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let name = path.display().to_string();
    let io = |source| BagError::Io {
        path: name.clone(),
        source,
    };
    let mut atomic = AtomicFile::create(path).map_err(io)?;
    {
        let mut writer =
            ImuBagWriter::new(BufWriter::new(atomic.file()), topics, compression, &name)?;
        fill(&mut writer)?;
        writer.finish()?.flush().map_err(io)?;
    }
    atomic.commit().map_err(io)
}
