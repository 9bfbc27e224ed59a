//! The records of an MCAP file in file order, with its chunks decompressed and their messages
//! decoded in parallel: the file is read through `mcap`'s sans-io linear reader, which hands
//! over each chunk whole; a batch of chunks (a few per thread, so memory stays bounded by the
//! batch, not the file) is decompressed (zstd, lz4 or none), checked against its CRC and
//! scanned on rayon's threads, then its schemas, channels and messages reach the caller in
//! file order, whatever the thread count.

use std::cell::RefCell;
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

thread_local! {
    /// Each thread's buffer for a decompressed chunk and its zstd context, kept from chunk to
    /// chunk: a fresh megabyte per chunk would cost a page fault per 4 KiB.
    static SCRATCH: RefCell<(Vec<u8>, Option<zstd::bulk::Decompressor<'static>>)> =
        const { RefCell::new((Vec::new(), None)) };
}

/// Decompress, check and scan one chunk record's body into `items` (cleared first).
fn chunk_items(body: &[u8], items: &mut Vec<Item>) -> Result<(), String> {
    items.clear();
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
    if header.compression.is_empty() {
        return scan_chunk(&data, size, header.uncompressed_crc, items);
    }
    SCRATCH.with_borrow_mut(|(out, zstd)| {
        out.clear();
        out.reserve(size);
        match header.compression.as_str() {
            "zstd" => {
                if zstd.is_none() {
                    *zstd =
                        Some(zstd::bulk::Decompressor::new().map_err(|e| format!("zstd: {e}"))?);
                }
                if let Some(z) = zstd {
                    z.decompress_to_buffer(&data[..], out)
                        .map_err(|e| format!("zstd: {e}"))?;
                }
            }
            "lz4" => {
                lz4::Decoder::new(&data[..])
                    .and_then(|mut d| d.read_to_end(out))
                    .map_err(|e| format!("lz4: {e}"))?;
            }
            other => {
                return Err(format!(
                    "chunk compression `{other}` is not zstd, lz4 or none"
                ));
            }
        }
        scan_chunk(out, size, header.uncompressed_crc, items)
    })
}

/// Check a chunk's decompressed `records` against its header's size and CRC, and scan them
/// into `items`.
fn scan_chunk(records: &[u8], size: usize, crc: u32, items: &mut Vec<Item>) -> Result<(), String> {
    if records.len() != size {
        return Err(format!(
            "a chunk of {} bytes where its header says {size}",
            records.len()
        ));
    }
    if crc != 0 && crc32fast::hash(records) != crc {
        return Err("a chunk whose CRC does not match its records".into());
    }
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
    Ok(())
}

/// One chunk of a batch: its record's body and, once decoded, its items; both buffers kept
/// from batch to batch.
#[derive(Default)]
struct Slot {
    body: Vec<u8>,
    items: Vec<Item>,
    /// What decoding it found wrong, if anything.
    fault: Option<String>,
}

/// A batch of chunks: the first `filled` slots are in use.
struct Batch {
    slots: Vec<Slot>,
    filled: usize,
}

impl Batch {
    fn new(size: usize) -> Self {
        Batch {
            slots: (0..size).map(|_| Slot::default()).collect(),
            filled: 0,
        }
    }

    fn is_full(&self) -> bool {
        self.filled == self.slots.len()
    }

    fn push(&mut self, body: &[u8]) {
        let slot = &mut self.slots[self.filled];
        slot.body.clear();
        slot.body.extend_from_slice(body);
        self.filled += 1;
    }

    /// Decompress, check and scan every chunk of the batch on rayon's threads.
    fn decode(&mut self) {
        self.slots[..self.filled]
            .par_iter_mut()
            .for_each(|slot| slot.fault = chunk_items(&slot.body, &mut slot.items).err());
    }
}

/// Reading a file's records: the batch being filled, the one decoded and waiting for the
/// caller, and the chunks handed over so far.
struct Pipeline {
    filling: Batch,
    ready: Batch,
    chunks: usize,
    name: String,
}

impl Pipeline {
    /// Hand the decoded batch's items to `f`, in order (a chunk that failed is an error
    /// naming its number).
    fn consume(
        ready: &mut Batch,
        chunks: &mut usize,
        name: &str,
        f: &mut (impl FnMut(Item) -> Result<(), BagError> + Send),
    ) -> Result<(), BagError> {
        let filled = std::mem::take(&mut ready.filled);
        for slot in &mut ready.slots[..filled] {
            *chunks += 1;
            if let Some(what) = slot.fault.take() {
                return Err(BagError::Chunk {
                    path: name.into(),
                    chunk: *chunks,
                    what,
                });
            }
            for item in slot.items.drain(..) {
                f(item)?;
            }
        }
        Ok(())
    }

    /// The batch being filled is full: decode it while the caller takes the one before.
    fn step(
        &mut self,
        f: &mut (impl FnMut(Item) -> Result<(), BagError> + Send),
    ) -> Result<(), BagError> {
        let Pipeline {
            filling,
            ready,
            chunks,
            name,
        } = self;
        let ((), consumed) = rayon::join(
            || filling.decode(),
            || Self::consume(ready, chunks, name, f),
        );
        consumed?;
        std::mem::swap(filling, ready);
        Ok(())
    }

    /// Every chunk so far to the caller (before a record outside the chunks, and at the
    /// end).
    fn flush(
        &mut self,
        f: &mut (impl FnMut(Item) -> Result<(), BagError> + Send),
    ) -> Result<(), BagError> {
        Self::consume(&mut self.ready, &mut self.chunks, &self.name, f)?;
        self.filling.decode();
        Self::consume(&mut self.filling, &mut self.chunks, &self.name, f)
    }
}

/// Every schema, channel and message of the MCAP file at `path` to `f`, in file order.
/// Chunks are decoded a batch at a time on rayon's threads, the next batch while `f` takes
/// the items of the one before; memory is bounded by two batches, not the file.
pub(super) fn for_each_item(
    path: &Path,
    mut f: impl FnMut(Item) -> Result<(), BagError> + Send,
) -> Result<(), BagError> {
    let name = path.display().to_string();
    let mut file = File::open(path).map_err(|source| BagError::Io {
        path: name.clone(),
        source,
    })?;
    let mut reader =
        LinearReader::new_with_options(LinearReaderOptions::default().with_emit_chunks(true));
    let batch_size = CHUNKS_PER_THREAD * rayon::current_num_threads();
    let mut pipeline = Pipeline {
        filling: Batch::new(batch_size),
        ready: Batch::new(batch_size),
        chunks: 0,
        name: name.clone(),
    };
    let mut records = 0usize;
    let progress = |chunks: usize, records: usize| {
        format!("after {chunks} chunks and {records} other records")
    };
    while let Some(event) = reader.next_event() {
        let event = event.map_err(|source| BagError::Mcap {
            path: name.clone(),
            at: progress(pipeline.chunks, records),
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
                    pipeline.filling.push(data);
                    if pipeline.filling.is_full() {
                        pipeline.step(&mut f)?;
                    }
                    continue;
                }
                records += 1;
                // Message indexes (one per channel after every chunk), chunk indexes,
                // statistics and the like carry nothing the readers use: they must not
                // flush the batch, or every chunk would be decoded alone.
                if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                    continue;
                }
                // A schema, channel or message between chunks comes after the chunks before
                // it.
                let item = if opcode == op::MESSAGE {
                    message(data)
                } else {
                    other(opcode, data).map_err(|source| BagError::Mcap {
                        path: name.clone(),
                        at: progress(pipeline.chunks, records),
                        source,
                    })?
                };
                pipeline.flush(&mut f)?;
                if let Some(item) = item {
                    f(item)?;
                }
            }
        }
    }
    pipeline.flush(&mut f)
}
