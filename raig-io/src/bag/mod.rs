//! ROS 2 bags (MCAP, rosbag2's default storage): an array's IMUs read from their
//! `sensor_msgs/msg/Imu` topics (`read`: streamed record by record, the topics aligned into
//! frames at the first IMU's stamps, gaps and drops reported per topic), the summary `raig
//! info` prints, and `sensor_msgs/msg/Imu` messages written to topics (`write`), with the
//! message's CDR codec (`cdr`). The container is the `mcap` crate's; no ROS install is needed.

pub mod cdr;
mod convert;
mod read;
mod records;
mod write;

use thiserror::Error;

pub use convert::{BagWritten, bag_array_file, write_bag_from_csv, write_csv_from_bag};
pub use read::{BagInfo, BagReport, ChannelInfo, PERIOD_SAMPLE, TopicReport, bag_info, read_bag};
pub use write::{BagCompression, ImuBagWriter, write_imu_bag};

/// What is wrong with one message of a topic.
#[derive(Debug, Error)]
pub enum MessageFault {
    /// Its payload is not a plain-CDR `sensor_msgs/msg/Imu`.
    #[error(transparent)]
    Cdr(#[from] cdr::CdrError),
    /// A reading is not a finite number.
    #[error("{field} is {value}, not a finite number")]
    NotFinite {
        /// The field (`angular_velocity.x`, ...).
        field: String,
        /// Its value.
        value: f64,
    },
    /// Its stamp is not after the one before it on the topic.
    #[error(
        "header stamp {stamp_ns} ns is not after the previous message's {previous_ns} ns (stamps must increase)"
    )]
    Stamp {
        /// Its stamp.
        stamp_ns: i64,
        /// The previous message's.
        previous_ns: i64,
    },
}

/// Why a bag cannot be read or written.
#[derive(Debug, Error)]
pub enum BagError {
    /// The file cannot be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The bag.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The MCAP container is damaged or truncated.
    #[error("{path}: not a complete MCAP file ({at}): {source}")]
    Mcap {
        /// The bag.
        path: String,
        /// How far reading got.
        at: String,
        /// What the `mcap` crate said.
        source: mcap::McapError,
    },
    /// A chunk cannot be opened.
    #[error("{path}: chunk {chunk}: {what}")]
    Chunk {
        /// The bag.
        path: String,
        /// The chunk's number in the file, from 1.
        chunk: usize,
        /// What is wrong.
        what: String,
    },
    /// An array topic holds another message type.
    #[error(
        "{path}: topic `{topic}` holds `{found}` messages encoded as `{encoding}`; an IMU topic needs sensor_msgs/msg/Imu in cdr"
    )]
    WrongType {
        /// The bag.
        path: String,
        /// The topic.
        topic: String,
        /// Its schema's name.
        found: String,
        /// Its message encoding.
        encoding: String,
    },
    /// One message cannot be used.
    #[error("{path}: topic `{topic}`, message {index}: {what}")]
    Message {
        /// The bag.
        path: String,
        /// The topic.
        topic: String,
        /// The message's number in the topic, from 1.
        index: u64,
        /// What is wrong.
        what: MessageFault,
    },
    /// A topic the array names is not in the bag.
    #[error(
        "{array}: `{key}` names topic `{topic}`, which {path} does not have; its topics: {present}"
    )]
    MissingTopic {
        /// The bag.
        path: String,
        /// The array file.
        array: String,
        /// The key naming the topic.
        key: String,
        /// The topic.
        topic: String,
        /// The bag's topics.
        present: String,
    },
    /// A topic has a channel and no message.
    #[error("{path}: topic `{topic}` has no messages")]
    NoMessages {
        /// The bag.
        path: String,
        /// The topic.
        topic: String,
    },
    /// The array reads no topic.
    #[error(
        "{array}: no enabled IMU names a topic; a bag is read through topics (topic = \"/imu0/data_raw\" in each [[imu]])"
    )]
    NoTopics {
        /// The array file.
        array: String,
    },
    /// No stamp of the first topic has a message of every other within the tolerance.
    #[error("{path}: no frame has a message of every IMU topic within the tolerance")]
    NoFrames {
        /// The bag.
        path: String,
    },
    /// The frames do not form a recording.
    #[error("{path}: {source}")]
    Recording {
        /// The bag.
        path: String,
        /// What is wrong.
        source: raig_core::RecordingError,
    },
    /// The CSV recording to convert cannot be read.
    #[error(transparent)]
    Csv(#[from] crate::csv_io::CsvError),
    /// A message cannot be written.
    #[error("{path}: {what}")]
    Write {
        /// The bag.
        path: String,
        /// What is wrong.
        what: String,
    },
}
