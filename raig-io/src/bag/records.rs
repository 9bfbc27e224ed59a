//! The records of an MCAP file in file order, with its chunks decompressed and their messages
//! decoded in parallel: the file is read through `mcap`'s sans-io linear reader, which hands
//! over each chunk whole; a batch of chunks (a few per thread, so memory stays bounded by the
//! batch, not the file) is decompressed (zstd, lz4 or none), checked against its CRC and
//! scanned on rayon's threads, then its schemas, channels and messages reach the caller in
//! file order, whatever the thread count.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::{Channel, Record, op};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use rayon::prelude::*;

use super::BagError;
use super::cdr::{CdrError, decode_imu_rates};

/// Bytes asked of the file at a time (the reader's own hint when larger).
const READ_SIZE: usize = 1 << 16;

/// Chunks decoded together, per rayon thread.
const CHUNKS_PER_THREAD: usize = 4;

/// The largest chunk accepted, uncompressed: a larger one is a damaged size field, or a file
/// that no bounded reader can take.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// What an Imu payload gives the readers.
#[derive(Clone, Copy, Debug)]
pub(super) struct Decoded {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    /// Angular velocity x, y, z (rad/s), then linear acceleration x, y, z (m/s^2).
    pub values: [f64; 6],
    /// `linear_acceleration_covariance[0] == -1`: the message carries no acceleration.
    pub no_acceleration: bool,
}

/// One record the readers use.
pub(super) enum Item {
    /// A schema: its id and name.
    Schema { id: u16, name: String },
    /// A channel.
    Channel(Box<Channel>),
    /// A message: its channel, log time, and its payload decoded as an Imu (an error for any
    /// other payload; only an Imu channel's caller looks at it).
    Message {
        channel_id: u16,
        log_time: u64,
        decoded: Result<Decoded, CdrError>,
    },
}

fn decode(payload: &[u8]) -> Result<Decoded, CdrError> {
    let (stamp_ns, f) = decode_imu_rates(payload)?;
    Ok(Decoded {
        stamp_ns,
        values: [f[0], f[1], f[2], f[3], f[4], f[5]],
        no_acceleration: f[6] == -1.0,
    })
}

/// A message record's body: channel id, sequence, log time, publish time, payload.
fn message(body: &[u8]) -> Option<Item> {
    if body.len() < 22 {
        return None;
    }
    let channel_id = u16::from_le_bytes([body[0], body[1]]);
    let log_time = u64::from_le_bytes(body[6..14].try_into().ok()?);
    Some(Item::Message {
        channel_id,
        log_time,
        decoded: decode(&body[22..]),
    })
}

/// The item of a record outside the messages' fast path (schemas and channels), if it is one.
fn other(opcode: u8, body: &[u8]) -> Result<Option<Item>, mcap::McapError> {
    Ok(match mcap::parse_record(opcode, body)? {
        Record::Schema { header, .. } => Some(Item::Schema {
            id: header.id,
            name: header.name,
        }),
        Record::Channel(channel) => Some(Item::Channel(Box::new(channel))),
        _ => None,
    })
}

/// Decompress, check and scan one chunk record's body into its items.
fn chunk_items(body: &[u8]) -> Result<Vec<Item>, String> {
    let Record::Chunk { header, data } =
        mcap::parse_record(op::CHUNK, body).map_err(|e| e.to_string())?
    else {
        return Err("not a chunk record".into());
    };
    if header.uncompressed_size > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk of {} bytes uncompressed, above the {MAX_CHUNK_BYTES} this reader takes",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let owned;
    let records: &[u8] = match header.compression.as_str() {
        "" => &data,
        "zstd" => {
            owned = zstd::bulk::decompress(&data, size).map_err(|e| format!("zstd: {e}"))?;
            &owned
        }
        "lz4" => {
            let mut out = Vec::with_capacity(size);
            lz4::Decoder::new(&data[..])
                .and_then(|mut d| d.read_to_end(&mut out))
                .map_err(|e| format!("lz4: {e}"))?;
            owned = out;
            &owned
        }
        other => {
            return Err(format!(
                "chunk compression `{other}` is not zstd, lz4 or none"
            ));
        }
    };
    if records.len() != size {
        return Err(format!(
            "a chunk of {} bytes where its header says {size}",
            records.len()
        ));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(records) != header.uncompressed_crc {
        return Err("a chunk whose CRC does not match its records".into());
    }
    let mut items = Vec::new();
    let mut at = 0;
    while at < records.len() {
        let head = records
            .get(at..at + 9)
            .ok_or("a record cut short in a chunk")?;
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
        let body = usize::try_from(len)
            .ok()
            .and_then(|len| records.get(at + 9..(at + 9).checked_add(len)?))
            .ok_or("a record longer than its chunk")?;
        at += 9 + body.len();
        let item = if opcode == op::MESSAGE {
            message(body)
        } else {
            other(opcode, body).map_err(|e| e.to_string())?
        };
        items.extend(item);
    }
    Ok(items)
}

/// Every schema, channel and message of the MCAP file at `path` to `f`, in file order: a
/// batch of chunks at a time is decoded on rayon's threads, then its items go to `f`.
pub(super) fn for_each_item(
    path: &Path,
    mut f: impl FnMut(Item) -> Result<(), BagError>,
) -> Result<(), BagError> {
    let name = path.display().to_string();
    let mut file = File::open(path).map_err(|source| BagError::Io {
        path: name.clone(),
        source,
    })?;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_emit_chunks(true));
    let batch_size = CHUNKS_PER_THREAD * rayon::current_num_threads();
    let mut batch: Vec<Vec<u8>> = Vec::with_capacity(batch_size);
    let mut chunks = 0usize;
    let mut records = 0usize;
    let progress = |chunks: usize, records: usize| {
        format!("after {chunks} chunks and {records} other records")
    };
    let flush = |batch: &mut Vec<Vec<u8>>,
                 chunks: &mut usize,
                 f: &mut dyn FnMut(Item) -> Result<(), BagError>|
     -> Result<(), BagError> {
        let decoded: Vec<Result<Vec<Item>, String>> =
            batch.par_iter().map(|body| chunk_items(body)).collect();
        batch.clear();
        for items in decoded {
            *chunks += 1;
            let items = items.map_err(|what| BagError::Chunk {
                path: name.clone(),
                chunk: *chunks,
                what,
            })?;
            for item in items {
                f(item)?;
            }
        }
        Ok(())
    };
    while let Some(event) = reader.next_event() {
        let event = event.map_err(|source| BagError::Mcap {
            path: name.clone(),
            at: progress(chunks, records),
            source,
        })?;
        match event {
            LinearReadEvent::ReadRequest(need) => {
                let n = file
                    .read(reader.insert(need.max(READ_SIZE)))
                    .map_err(|source| BagError::Io {
                        path: name.clone(),
                        source,
                    })?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode == op::CHUNK {
                    batch.push(data.to_vec());
                    if batch.len() >= batch_size {
                        flush(&mut batch, &mut chunks, &mut f)?;
                    }
                    continue;
                }
                records += 1;
                // A record between chunks comes after the chunks before it.
                let item = if opcode == op::MESSAGE {
                    message(data)
                } else {
                    other(opcode, data).map_err(|source| BagError::Mcap {
                        path: name.clone(),
                        at: progress(chunks, records),
                        source,
                    })?
                };
                flush(&mut batch, &mut chunks, &mut f)?;
                if let Some(item) = item {
                    f(item)?;
                }
            }
        }
    }
    flush(&mut batch, &mut chunks, &mut f)
}
