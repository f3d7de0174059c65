//! Publishing and subscribing raw CDR, whatever the type: what a recorder and a bag player need.
//!
//! ros2-client 0.12 has no public API for untyped topics, so these go to RustDDS directly with a
//! pass-through adapter. The topics follow the ROS 2 naming (`rt/` prefix, `pkg::msg::dds_::T_`
//! type names), so ROS 2 peers match them like any other.

use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::{RTPSEntity, RepresentationIdentifier, TopicKind};

use crate::RosError;
use crate::qos::QosProfile;

/// One serialized message: the 4-byte CDR encapsulation header and the body, as rosbag2 stores it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// Error of the pass-through adapter (only for a payload without room for a header).
#[derive(Debug, thiserror::Error)]
#[error("raw CDR payload of {0} bytes has no 4-byte encapsulation header")]
pub struct RawCdrError(pub usize);

/// The pass-through (de)serializer adapter.
pub struct RawAdapter;

/// The pass-through decoder.
#[derive(Clone, Copy)]
pub struct RawDecoder;

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = RawCdrError;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[
            RepresentationIdentifier::CDR_LE,
            RepresentationIdentifier::CDR_BE,
        ]
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = RawCdrError;
    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, RawCdrError> {
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(v))
    }
}

impl SerializerAdapter<RawCdr> for RawAdapter {
    type Error = RawCdrError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<rustdds::bytes::Bytes, RawCdrError> {
        if value.0.len() < 4 {
            return Err(RawCdrError(value.0.len()));
        }
        Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0[4..]))
    }
}

/// A raw sample as received.
#[derive(Debug, Clone)]
pub struct RawSample {
    /// The serialized message (header + body).
    pub data: Vec<u8>,
    /// Receive time, ns since the Unix epoch (system clock).
    pub receive_time_ns: i64,
    /// The writer's source timestamp, ns since the Unix epoch, when it sent one.
    pub source_time_ns: Option<i64>,
    /// GUID of the writer.
    pub writer: rustdds::GUID,
}

/// A reader of any type's raw CDR.
pub struct RawSubscription {
    reader: rustdds::no_key::SimpleDataReader<RawCdr, RawAdapter>,
    /// The topic name (ROS form, absolute).
    pub topic: String,
    /// The ROS type name (`pkg/msg/Type`).
    pub type_name: String,
}

/// A writer of any type's raw CDR.
pub struct RawPublisher {
    writer: rustdds::no_key::DataWriter<RawCdr, RawAdapter>,
    /// The topic name (ROS form, absolute).
    pub topic: String,
    /// The ROS type name (`pkg/msg/Type`).
    pub type_name: String,
}

fn dds_topic(
    participant: &rustdds::DomainParticipant,
    topic: &str,
    type_name: &str,
    qos: &QosProfile,
) -> Result<rustdds::Topic, RosError> {
    let dds_name = format!("rt{topic}");
    let dds_type = morphwing_msgs::dds_type_name(type_name);
    let q: rustdds::QosPolicies = qos.into();
    participant
        .create_topic(dds_name, dds_type, &q, TopicKind::NoKey)
        .map_err(|e| RosError::Dds(format!("creating topic {topic} ({type_name}): {e:?}")))
}

/// RTPS time (seconds and 2^-32 fractions since the Unix epoch) to ns since the Unix epoch.
pub fn timestamp_ns(t: rustdds::Timestamp) -> i64 {
    let ticks = t.to_ticks();
    let secs = (ticks >> 32) as i64;
    let frac = ticks & 0xffff_ffff;
    secs * 1_000_000_000 + ((frac * 1_000_000_000) >> 32) as i64
}

/// ns since the Unix epoch to RTPS time (rounded to the nearest tick).
pub fn timestamp_from_ns(ns: i64) -> rustdds::Timestamp {
    let ns = ns.max(0) as u64;
    let secs = ns / 1_000_000_000;
    let frac = (((ns % 1_000_000_000) << 32) + 500_000_000) / 1_000_000_000;
    rustdds::Timestamp::from_ticks((secs << 32) + frac)
}

impl RawSubscription {
    /// Subscribes to `topic` (absolute ROS name) of type `type_name` with `qos`.
    pub fn new(
        participant: &rustdds::DomainParticipant,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<Self, RosError> {
        let t = dds_topic(participant, topic, type_name, qos)?;
        let q: rustdds::QosPolicies = qos.into();
        let sub = participant
            .create_subscriber(&q)
            .map_err(|e| RosError::Dds(format!("subscriber for {topic}: {e:?}")))?;
        let reader = sub
            .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&t, Some(q))
            .map_err(|e| RosError::Dds(format!("reader for {topic}: {e:?}")))?;
        Ok(Self {
            reader,
            topic: topic.to_string(),
            type_name: type_name.to_string(),
        })
    }

    /// Takes one sample if there is one.
    pub fn try_take(&self) -> Result<Option<RawSample>, RosError> {
        match self.reader.try_take_one() {
            Ok(Some(cc)) => {
                let receive_time_ns = crate::clock::system_now_ns();
                Ok(Some(RawSample {
                    data: cc.sample.0,
                    receive_time_ns,
                    source_time_ns: cc.write_options.source_timestamp().map(timestamp_ns),
                    writer: cc.writer_guid,
                }))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(RosError::Dds(format!("reading {}: {e:?}", self.topic))),
        }
    }

    /// Waits for the next sample.
    pub async fn next(&self) -> Result<RawSample, RosError> {
        use futures::StreamExt;
        let mut s = Box::pin(self.reader.as_async_stream());
        match s.next().await {
            Some(Ok(cc)) => Ok(RawSample {
                data: cc.sample.0,
                receive_time_ns: crate::clock::system_now_ns(),
                source_time_ns: cc.write_options.source_timestamp().map(timestamp_ns),
                writer: cc.writer_guid,
            }),
            Some(Err(e)) => Err(RosError::Dds(format!("reading {}: {e:?}", self.topic))),
            None => Err(RosError::Dds(format!("reader of {} closed", self.topic))),
        }
    }

    /// The reader's GUID.
    pub fn guid(&self) -> rustdds::GUID {
        self.reader.guid()
    }
}

impl RawPublisher {
    /// Creates a writer for `topic` (absolute ROS name) of type `type_name` with `qos`.
    pub fn new(
        participant: &rustdds::DomainParticipant,
        topic: &str,
        type_name: &str,
        qos: &QosProfile,
    ) -> Result<Self, RosError> {
        let t = dds_topic(participant, topic, type_name, qos)?;
        let q: rustdds::QosPolicies = qos.into();
        let publisher = participant
            .create_publisher(&q)
            .map_err(|e| RosError::Dds(format!("publisher for {topic}: {e:?}")))?;
        let writer = publisher
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&t, Some(q))
            .map_err(|e| RosError::Dds(format!("writer for {topic}: {e:?}")))?;
        Ok(Self {
            writer,
            topic: topic.to_string(),
            type_name: type_name.to_string(),
        })
    }

    /// Publishes serialized bytes (with their 4-byte little-endian CDR header), stamping the
    /// sample with `source_time_ns` (ns since the Unix epoch) when given.
    pub fn publish(&self, data: &[u8], source_time_ns: Option<i64>) -> Result<(), RosError> {
        if data.len() < 4 {
            return Err(RosError::Dds(format!(
                "{}: a CDR message needs a 4-byte header, got {} bytes",
                self.topic,
                data.len()
            )));
        }
        if data[0..2] != [0x00, 0x01] {
            return Err(RosError::Dds(format!(
                "{}: only little-endian CDR (00 01) can be published, header is {:02x} {:02x}",
                self.topic, data[0], data[1]
            )));
        }
        let ts = source_time_ns.map(timestamp_from_ns);
        self.writer
            .write(RawCdr(data.to_vec()), ts)
            .map_err(|e| RosError::Dds(format!("writing {}: {e:?}", self.topic)))
    }

    /// The writer's GUID.
    pub fn guid(&self) -> rustdds::GUID {
        self.writer.guid()
    }

    /// Number of matched readers, as RustDDS sees them.
    pub fn matched_readers(&self, participant: &rustdds::DomainParticipant) -> usize {
        let dds_name = format!("rt{}", self.topic);
        participant
            .discovered_readers()
            .iter()
            .filter(|r| r.subscription_topic_data.topic_name() == &dds_name)
            .count()
    }
}
