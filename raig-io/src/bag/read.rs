//! Reading a bag: its records in file order (`records`: a batch of chunks at a time, never the
//! whole file), the IMU topics' messages checked (type, CDR layout, finite values, increasing
//! stamps) and aligned into the array's frames; and the summary `raig info` prints.

use std::collections::{HashMap, VecDeque};
use std::path::Path;

use raig_core::attitude::Axis;
use raig_core::{Metadata, Recording};
use serde::Serialize;

use super::BagError;
use super::cdr::IMU_TYPE;
use super::records::{Item, for_each_item};
use crate::array::{ArrayDescription, BagStamps, topic_column};
use crate::checks::{GapTally, TimeGap};

/// A slot per channel id (the message loop's lookup: an index, not a hash, per message).
#[derive(Default)]
struct ChannelSlots(Vec<Option<usize>>);

impl ChannelSlots {
    fn insert(&mut self, id: u16, slot: usize) {
        let i = usize::from(id);
        if self.0.len() <= i {
            self.0.resize(i + 1, None);
        }
        self.0[i] = Some(slot);
    }

    fn get(&self, id: u16) -> Option<usize> {
        self.0.get(usize::from(id)).copied().flatten()
    }
}

/// Intervals of a topic's first stamps whose median is its nominal period.
pub const PERIOD_SAMPLE: usize = 16;

/// The nominal period of the first stamps `stamps_ns` (the median interval), ns.
fn median_interval_ns(stamps_ns: &[i64]) -> Option<i64> {
    let mut steps: Vec<i64> = stamps_ns.windows(2).map(|w| w[1] - w[0]).collect();
    if steps.is_empty() {
        return None;
    }
    let rank = steps.len() / 2;
    Some(*steps.select_nth_unstable(rank).1)
}

/// One topic's stamps as they come: its first few (for the nominal period), then its gaps.
#[derive(Debug, Default)]
struct StampTally {
    first_ns: Vec<i64>,
    tally: Option<GapTally>,
    last_ns: Option<i64>,
    messages: u64,
}

impl StampTally {
    /// The next stamp, of message `index` (from 0) of the topic.
    fn push(&mut self, stamp_ns: i64) {
        self.messages += 1;
        self.last_ns = Some(stamp_ns);
        match &mut self.tally {
            Some(t) => t.check(self.messages, stamp_ns as f64 * 1e-9),
            None => {
                self.first_ns.push(stamp_ns);
                if self.first_ns.len() > PERIOD_SAMPLE {
                    self.start_tally();
                }
            }
        }
    }

    fn start_tally(&mut self) {
        if let Some(period) = median_interval_ns(&self.first_ns) {
            let mut tally = GapTally::new(period as f64 * 1e-9);
            for (k, &s) in self.first_ns.iter().enumerate() {
                tally.check(k as u64 + 1, s as f64 * 1e-9);
            }
            self.tally = Some(tally);
        }
    }

    fn nominal_period_ns(&self) -> Option<i64> {
        median_interval_ns(&self.first_ns)
    }

    /// The gaps listed (their `line` is the message's number in the topic, from 1) and how
    /// many.
    fn gaps(mut self) -> (Vec<TimeGap>, usize) {
        if self.tally.is_none() {
            self.start_tally();
        }
        self.tally.map(GapTally::found).unwrap_or_default()
    }
}

/// What reading one IMU topic of a bag found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TopicReport {
    /// The topic.
    pub topic: String,
    /// The IMU of the array it gives.
    pub imu: String,
    /// Its messages.
    pub messages: u64,
    /// Its nominal period (the median of its first intervals), s.
    pub nominal_period_s: Option<f64>,
    /// Its gaps in time, the first few (`line` is the message's number in the topic).
    pub gaps: Vec<TimeGap>,
    /// How many gaps in all.
    pub gap_count: usize,
    /// Messages no frame used (none of the reference's stamps within the tolerance).
    pub unused: u64,
    /// Frames of the reference topic dropped because this topic had no message within the
    /// tolerance of their stamp.
    pub frames_missing: u64,
    /// Messages that say they carry no linear acceleration
    /// (`linear_acceleration_covariance[0] = -1`).
    pub no_acceleration: u64,
}

/// What reading a bag found: how the frames were formed, and per topic its count, gaps and
/// drops.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BagReport {
    /// The frames formed.
    pub frames: usize,
    /// The first frame's stamp, ns: the frames' `t_s` are seconds after it.
    pub start_stamp_ns: i64,
    /// The topic whose stamps are the frames' (the first IMU's).
    pub reference_topic: String,
    /// Which time stamped the messages (`header` or `log-time`, the array file's `stamps`).
    pub stamps: BagStamps,
    /// The tolerance within which another topic's message joins a frame: half the reference's
    /// nominal period, ns.
    pub tolerance_ns: i64,
    /// Per IMU topic, in the array's order.
    pub topics: Vec<TopicReport>,
}

impl BagReport {
    /// A line on how the frames were formed, for the CLI.
    pub fn method_line(&self) -> String {
        format!(
            "{} frames at the {} stamps of {}: each other topic's message nearest in stamp within {} us (half its nominal period); t_s is seconds after stamp {} ns",
            self.frames,
            match self.stamps {
                BagStamps::Header => "header",
                BagStamps::LogTime => "log-time",
            },
            self.reference_topic,
            self.tolerance_ns as f64 / 1e3,
            self.start_stamp_ns
        )
    }

    /// A warning per topic with gaps, unused messages or missing frames.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        for t in &self.topics {
            for gap in &t.gaps {
                out.push(format!("{}: message {gap}", t.topic));
            }
            if t.gap_count > t.gaps.len() {
                out.push(format!(
                    "{}: {} more gaps in time",
                    t.topic,
                    t.gap_count - t.gaps.len()
                ));
            }
            if t.unused > 0 {
                out.push(format!(
                    "{}: {} of {} messages joined no frame (no reference stamp within the tolerance)",
                    t.topic, t.unused, t.messages
                ));
            }
            if t.frames_missing > 0 {
                out.push(format!(
                    "{}: {} frames dropped, this topic had no message within the tolerance",
                    t.topic, t.frames_missing
                ));
            }
        }
        out
    }
}

/// One wanted topic while reading.
struct Wanted {
    topic: String,
    imu: usize,
    key: String,
    channel: bool,
    stamps: StampTally,
    queue: VecDeque<(i64, [f64; 6])>,
    unused: u64,
    frames_missing: u64,
    no_acceleration: u64,
}

/// The frames being formed: the reference topic's stamps, the others' nearest messages.
struct Sync {
    topics: Vec<Wanted>,
    tolerance_ns: Option<i64>,
    start_ns: Option<i64>,
    row: Vec<f64>,
    out: Recording,
}

impl Sync {
    /// Form every frame that can be formed now (all of them at the end of the file).
    fn drain(&mut self, eof: bool, path: &str) -> Result<(), BagError> {
        let tolerance = match self.tolerance_ns {
            Some(t) => t,
            None => {
                let reference = &self.topics[0].stamps;
                if reference.first_ns.len() <= PERIOD_SAMPLE && !eof {
                    return Ok(());
                }
                let t = reference.nominal_period_ns().map_or(0, |p| p / 2);
                self.tolerance_ns = Some(t);
                t
            }
        };
        while let Some(&(t, values)) = self.topics[0].queue.front() {
            let decidable = self.topics[1..].iter().all(|w| {
                eof || w
                    .queue
                    .back()
                    .is_some_and(|&(s, _)| s > t.saturating_add(tolerance))
            });
            if !decidable {
                return Ok(());
            }
            self.topics[0].queue.pop_front();
            self.row[..6].copy_from_slice(&values);
            let mut complete = true;
            for (j, w) in self.topics.iter_mut().enumerate().skip(1) {
                while w
                    .queue
                    .front()
                    .is_some_and(|&(s, _)| s < t.saturating_sub(tolerance))
                {
                    w.queue.pop_front();
                    w.unused += 1;
                }
                // The nearest of the messages within the tolerance (the earlier on a tie):
                // the stamps increase, so the distance falls then rises, and the search
                // stops at the first message farther than the best.
                let mut best: Option<(usize, i64)> = None;
                for (k, &(s, _)) in w.queue.iter().enumerate() {
                    let d = (s - t).abs();
                    if s > t.saturating_add(tolerance) || best.is_some_and(|(_, b)| d >= b) {
                        break;
                    }
                    best = Some((k, d));
                }
                let best = best.map(|(k, _)| k);
                match best {
                    Some(k) => {
                        w.unused += k as u64;
                        w.queue.drain(..k);
                        let (_, v) = w.queue.pop_front().unwrap_or_default();
                        self.row[6 * j..6 * j + 6].copy_from_slice(&v);
                    }
                    None => {
                        w.frames_missing += 1;
                        complete = false;
                    }
                }
            }
            if !complete {
                continue;
            }
            let start = *self.start_ns.get_or_insert(t);
            let time_s = (t - start) as f64 / 1e9;
            self.out
                .push_frame(time_s, &self.row, None, None)
                .map_err(|source| BagError::Recording {
                    path: path.into(),
                    source,
                })?;
        }
        Ok(())
    }
}

/// The IMUs of `description` read from topics: (IMU index, topic), enabled ones, in order.
fn topics_of(description: &ArrayDescription) -> Vec<(usize, &str)> {
    description
        .imus
        .iter()
        .enumerate()
        .filter(|(_, i)| i.enabled)
        .filter_map(|(k, i)| i.topic.as_deref().map(|t| (k, t)))
        .collect()
}

/// The six columns an IMU topic gives (angular velocity then linear acceleration, x, y, z),
/// named as its array IMU's columns.
fn topic_columns(topic: &str) -> impl Iterator<Item = String> + '_ {
    ["angular_velocity", "linear_acceleration"]
        .into_iter()
        .flat_map(move |field| {
            Axis::ALL.map(move |a| topic_column(topic, &format!("{field}.{}", a.name())))
        })
}

/// Read the IMU topics of `description` (every enabled IMU with a `topic`) from the bag at
/// `path` into one recording of raw columns, angular velocity in rad/s and linear
/// acceleration in m/s^2 (named by [`topic_column`]: what
/// [`ArrayDescription::body_axes_of`] and [`ArrayDescription::specific_force_of`] read), one
/// frame per message of the first IMU's topic, joined by each other topic's message nearest
/// in stamp within half the first's nominal period; `t_s` is seconds after the first frame's
/// stamp. Errors name the topic and the message's number in it.
pub fn read_bag(
    path: &Path,
    description: &ArrayDescription,
    origin_array: &str,
) -> Result<(Recording, BagReport), BagError> {
    let name = path.display().to_string();
    let wanted = topics_of(description);
    if wanted.is_empty() {
        return Err(BagError::NoTopics {
            array: origin_array.into(),
        });
    }
    let columns: Vec<String> = wanted.iter().flat_map(|(_, t)| topic_columns(t)).collect();
    let metadata = Metadata {
        source: name.clone(),
        scale_to_dps: 1.0,
        extra: Default::default(),
    };
    let out = Recording::new(columns, metadata).map_err(|source| BagError::Recording {
        path: name.clone(),
        source,
    })?;
    let mut sync = Sync {
        topics: wanted
            .iter()
            .map(|&(imu, topic)| Wanted {
                topic: topic.to_string(),
                imu,
                key: format!("imu `{}`.topic", description.imus[imu].name),
                channel: false,
                stamps: StampTally::default(),
                queue: VecDeque::new(),
                unused: 0,
                frames_missing: 0,
                no_acceleration: 0,
            })
            .collect(),
        tolerance_ns: None,
        start_ns: None,
        row: vec![0.0; 6 * wanted.len()],
        out,
    };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut channels = ChannelSlots::default();
    let mut present: Vec<String> = Vec::new();
    for_each_item(path, |item| {
        match item {
            Item::Schema { id, name } => {
                schemas.insert(id, name);
            }
            Item::Channel(channel) => {
                present.push(channel.topic.clone());
                let Some(slot) = sync.topics.iter().position(|w| w.topic == channel.topic) else {
                    return Ok(());
                };
                let found = schemas
                    .get(&channel.schema_id)
                    .cloned()
                    .unwrap_or_else(|| "no schema".into());
                if found != IMU_TYPE || channel.message_encoding != "cdr" {
                    return Err(BagError::WrongType {
                        path: name.clone(),
                        topic: channel.topic,
                        found,
                        encoding: channel.message_encoding,
                    });
                }
                sync.topics[slot].channel = true;
                channels.insert(channel.id, slot);
            }
            Item::Message {
                channel_id,
                log_time,
                decoded,
            } => {
                let Some(slot) = channels.get(channel_id) else {
                    return Ok(());
                };
                let w = &mut sync.topics[slot];
                let index = w.stamps.messages + 1;
                let message_error = |what: super::MessageFault| BagError::Message {
                    path: name.clone(),
                    topic: w.topic.clone(),
                    index,
                    what,
                };
                let mut d = decoded.map_err(|e| message_error(super::MessageFault::Cdr(e)))?;
                if description.stamps == BagStamps::LogTime {
                    d.stamp_ns = i64::try_from(log_time).unwrap_or(i64::MAX);
                }
                if let Some(k) = d.values.iter().position(|v| !v.is_finite()) {
                    let field = if k < 3 {
                        "angular_velocity"
                    } else {
                        "linear_acceleration"
                    };
                    return Err(message_error(super::MessageFault::NotFinite {
                        field: format!("{field}.{}", Axis::ALL[k % 3].name()),
                        value: d.values[k],
                    }));
                }
                if let Some(previous) = w.stamps.last_ns
                    && d.stamp_ns <= previous
                {
                    return Err(message_error(super::MessageFault::Stamp {
                        stamp_ns: d.stamp_ns,
                        previous_ns: previous,
                    }));
                }
                if d.no_acceleration {
                    w.no_acceleration += 1;
                }
                w.stamps.push(d.stamp_ns);
                w.queue.push_back((d.stamp_ns, d.values));
                sync.drain(false, &name)?;
            }
        }
        Ok(())
    })?;
    for w in &sync.topics {
        if !w.channel {
            present.sort();
            present.dedup();
            return Err(BagError::MissingTopic {
                path: name.clone(),
                array: origin_array.into(),
                key: w.key.clone(),
                topic: w.topic.clone(),
                present: if present.is_empty() {
                    "none".into()
                } else {
                    present.join(", ")
                },
            });
        }
        if w.stamps.messages == 0 {
            return Err(BagError::NoMessages {
                path: name.clone(),
                topic: w.topic.clone(),
            });
        }
    }
    sync.drain(true, &name)?;
    let Sync {
        topics,
        tolerance_ns,
        start_ns,
        out,
        ..
    } = sync;
    let Some(start_stamp_ns) = start_ns else {
        return Err(BagError::NoFrames { path: name });
    };
    let reference_topic = topics[0].topic.clone();
    let topics = topics
        .into_iter()
        .map(|w| {
            let nominal_period_s = w.stamps.nominal_period_ns().map(|p| p as f64 * 1e-9);
            let messages = w.stamps.messages;
            let (gaps, gap_count) = w.stamps.gaps();
            TopicReport {
                topic: w.topic,
                imu: description.imus[w.imu].name.clone(),
                messages,
                nominal_period_s,
                gaps,
                gap_count,
                unused: w.unused + w.queue.len() as u64,
                frames_missing: w.frames_missing,
                no_acceleration: w.no_acceleration,
            }
        })
        .collect();
    let frames = out.len();
    let mut out = out;
    out.metadata_mut()
        .extra
        .insert("start_stamp_ns".into(), start_stamp_ns.to_string());
    Ok((
        out,
        BagReport {
            frames,
            start_stamp_ns,
            reference_topic,
            stamps: description.stamps,
            tolerance_ns: tolerance_ns.unwrap_or(0),
            topics,
        },
    ))
}

/// One channel of a bag, as `raig info` lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelInfo {
    /// The topic.
    pub topic: String,
    /// Its message type (the schema's name), or `""` without a schema.
    pub message_type: String,
    /// Its message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Its messages.
    pub messages: u64,
    /// The first and last stamp, s (header stamps for `sensor_msgs/msg/Imu`, else log times).
    pub first_s: Option<f64>,
    /// The last stamp, s.
    pub last_s: Option<f64>,
    /// Messages per second over the topic's span.
    pub rate_hz: Option<f64>,
    /// Its nominal period (the median of its first intervals), s.
    pub nominal_period_s: Option<f64>,
    /// Its gaps, the first few (`line` is the message's number in the topic).
    pub gaps: Vec<TimeGap>,
    /// How many gaps in all.
    pub gap_count: usize,
    /// Messages whose stamp is not after the one before.
    pub not_increasing: u64,
}

/// What a bag holds, per channel (`raig info bag.mcap`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BagInfo {
    /// The file.
    pub file: String,
    /// Per channel, in the order the bag declares them.
    pub channels: Vec<ChannelInfo>,
}

/// Read every record of the bag at `path` and summarise its channels (Imu messages are
/// decoded for their header stamps; an Imu payload that does not decode is an error naming
/// its topic and number).
pub fn bag_info(path: &Path) -> Result<BagInfo, BagError> {
    let name = path.display().to_string();
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut slots = ChannelSlots::default();
    let mut channels: Vec<(ChannelInfo, StampTally, bool)> = Vec::new();
    for_each_item(path, |item| {
        match item {
            Item::Schema { id, name } => {
                schemas.insert(id, name);
            }
            // The summary section repeats the channels: each is listed once.
            Item::Channel(channel) if slots.get(channel.id).is_none() => {
                let message_type = schemas.get(&channel.schema_id).cloned().unwrap_or_default();
                let imu = message_type == IMU_TYPE && channel.message_encoding == "cdr";
                slots.insert(channel.id, channels.len());
                channels.push((
                    ChannelInfo {
                        topic: channel.topic,
                        message_type,
                        encoding: channel.message_encoding,
                        messages: 0,
                        first_s: None,
                        last_s: None,
                        rate_hz: None,
                        nominal_period_s: None,
                        gaps: Vec::new(),
                        gap_count: 0,
                        not_increasing: 0,
                    },
                    StampTally::default(),
                    imu,
                ));
            }
            Item::Channel(_) => {}
            Item::Message {
                channel_id,
                log_time,
                decoded,
            } => {
                let Some(slot) = slots.get(channel_id) else {
                    return Ok(());
                };
                let (info, stamps, imu) = &mut channels[slot];
                let stamp = if *imu {
                    decoded
                        .map_err(|e| BagError::Message {
                            path: name.clone(),
                            topic: info.topic.clone(),
                            index: stamps.messages + info.not_increasing + 1,
                            what: super::MessageFault::Cdr(e),
                        })?
                        .stamp_ns
                } else {
                    i64::try_from(log_time).unwrap_or(i64::MAX)
                };
                if stamps.last_ns.is_some_and(|p| stamp <= p) {
                    info.not_increasing += 1;
                } else {
                    stamps.push(stamp);
                }
                info.first_s.get_or_insert(stamp as f64 * 1e-9);
                info.last_s = Some(stamp as f64 * 1e-9);
            }
        }
        Ok(())
    })?;
    Ok(BagInfo {
        file: name,
        channels: channels
            .into_iter()
            .map(|(mut info, stamps, _)| {
                info.messages = stamps.messages + info.not_increasing;
                info.nominal_period_s = stamps.nominal_period_ns().map(|p| p as f64 * 1e-9);
                if let (Some(a), Some(b)) = (info.first_s, info.last_s)
                    && b > a
                {
                    info.rate_hz = Some((info.messages - 1) as f64 / (b - a));
                }
                let (gaps, count) = stamps.gaps();
                info.gaps = gaps;
                info.gap_count = count;
                info
            })
            .collect(),
    })
}
