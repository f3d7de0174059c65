//! Rust types of the ROS 2 interface package `morphwing_msgs`, and of the standard ROS 2 Jazzy
//! interfaces morphwing uses, generated at build time from the `.msg`/`.srv` files (the one source
//! of truth): `msgs/msg`, `msgs/srv` and `msgs/ros_std/<pkg>/{msg,srv}` (verbatim copies of the
//! Jazzy files; a test compares them with the files the Jazzy wheels install).
//!
//! - Our own types are at [`msg`] and [`srv`]; the standard ones under their package:
//!   [`std_msgs::msg::Header`], [`sensor_msgs::msg::Imu`], [`std_srvs::srv::Trigger`], ...
//! - Field names and order are those of the `.msg` file. Mapping (as ros2-client and
//!   rmw_fastrtps use it, XCDR1): `bool` -> bool (1 byte), `byte`/`char`/`uint8` -> u8,
//!   `intN`/`uintN` -> iN/uN, `float32/64` -> f32/f64, `string` -> String, `T[N]` -> `[T; N]`
//!   (no length prefix), `T[]`/`T[<=N]` -> `Vec<T>` (u32 count), constants -> associated consts.
//! - Every message implements [`RosMessage`]: its type name, its full `ros2msg` definition text in
//!   the layout rosbag2 writes into MCAP schemas, and CDR (de)serialization with the
//!   encapsulation header, byte-identical to `rclpy.serialization.serialize_message`.

pub mod idl;
pub mod time;

mod generated {
    include!(concat!(env!("OUT_DIR"), "/generated.rs"));
}

pub use generated::*;

/// A `wstring` value (UTF-16 code units). None of morphwing's interfaces uses `wstring`; the type
/// exists so that the generator can map it.
pub type WString = Vec<u16>;

/// The 4-byte encapsulation header of little-endian plain CDR (`CDR_LE`, options 0).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The 4-byte encapsulation header of big-endian plain CDR (`CDR_BE`).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// An error decoding CDR bytes.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// Fewer than 4 bytes: no encapsulation header.
    #[error("CDR payload of {0} bytes is too short for the 4-byte encapsulation header")]
    TooShort(usize),
    /// An encapsulation other than plain CDR (XCDR2 or PL_CDR).
    #[error("unsupported CDR encapsulation {0:#04x}{1:02x} (only CDR_LE and CDR_BE are supported)")]
    Encapsulation(u8, u8),
    /// The body did not decode as the expected type.
    #[error("CDR body does not decode as {type_name}: {message}")]
    Body {
        /// The type being decoded.
        type_name: &'static str,
        /// What the decoder reported.
        message: String,
    },
    /// Encoding failed (only for values CDR cannot represent, e.g. sequences over 2^32 elements).
    #[error("cannot encode {type_name} as CDR: {message}")]
    Encode {
        /// The type being encoded.
        type_name: &'static str,
        /// What the encoder reported.
        message: String,
    },
}

/// A ROS 2 message type.
pub trait RosMessage: serde::Serialize + serde::de::DeserializeOwned + Clone + Default {
    /// The ROS 2 type name, `pkg/msg/Type`.
    const TYPE_NAME: &'static str;
    /// The full `ros2msg` definition: the type's `.msg` text, then every dependency once, each
    /// after an 80-`=` line and `MSG: pkg/Type`, in rosbag2's order.
    const DEFINITION: &'static str;

    /// The DDS type name (`pkg::msg::dds_::Type_`).
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }

    /// Serializes to CDR: the `CDR_LE` encapsulation header, then the body. Alignment padding is
    /// zero (Fast CDR leaves it uninitialized, so rclpy's bytes can differ from ours there, and
    /// only there).
    fn to_cdr(&self) -> Result<Vec<u8>, CdrError> {
        let mut out = Vec::with_capacity(64);
        out.extend_from_slice(&CDR_LE_HEADER);
        let body = cdr_encoding::to_vec::<Self, byteorder::LittleEndian>(self).map_err(|e| {
            CdrError::Encode {
                type_name: Self::TYPE_NAME,
                message: e.to_string(),
            }
        })?;
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Deserializes CDR bytes (with encapsulation header, either endianness).
    fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        if bytes.len() < 4 {
            return Err(CdrError::TooShort(bytes.len()));
        }
        let body = &bytes[4..];
        let result = match (bytes[0], bytes[1]) {
            (0x00, 0x01) => cdr_encoding::from_bytes::<Self, byteorder::LittleEndian>(body),
            (0x00, 0x00) => cdr_encoding::from_bytes::<Self, byteorder::BigEndian>(body),
            (a, b) => return Err(CdrError::Encapsulation(a, b)),
        };
        result.map(|(v, _)| v).map_err(|e| CdrError::Body {
            type_name: Self::TYPE_NAME,
            message: e.to_string(),
        })
    }
}

/// A ROS 2 service type.
pub trait RosService {
    /// The request message.
    type Request: RosMessage;
    /// The response message.
    type Response: RosMessage;
    /// The ROS 2 type name, `pkg/srv/Type`.
    const TYPE_NAME: &'static str;
}

/// The DDS type name of a ROS 2 type name: `pkg/msg/Type` -> `pkg::msg::dds_::Type_`
/// (also accepts `pkg/Type`, taken as a message).
pub fn dds_type_name(type_name: &str) -> String {
    let parts: Vec<&str> = type_name.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        [pkg, name] => format!("{pkg}::msg::dds_::{name}_"),
        _ => type_name.to_string(),
    }
}

/// The ROS 2 type name of a DDS type name: `pkg::msg::dds_::Type_` -> `pkg/msg/Type`.
/// Returns `None` for names that do not follow the ROS 2 convention.
pub fn ros_type_name(dds_name: &str) -> Option<String> {
    let parts: Vec<&str> = dds_name.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] => {
            let name = name.strip_suffix('_')?;
            Some(format!("{pkg}/{kind}/{name}"))
        }
        _ => None,
    }
}

impl builtin_interfaces::msg::Time {
    /// The time `ns` nanoseconds after the epoch of its clock (negative before it).
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }

    /// The time in nanoseconds after the epoch of its clock.
    pub fn to_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    /// The time in seconds after the epoch of its clock.
    pub fn to_secs_f64(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }

    /// The time `s` seconds after the epoch of its clock.
    pub fn from_secs_f64(s: f64) -> Self {
        Self::from_nanos((s * 1e9).round() as i64)
    }
}

impl builtin_interfaces::msg::Duration {
    /// A duration of `ns` nanoseconds.
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }

    /// The duration in nanoseconds.
    pub fn to_nanos(&self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

impl std_msgs::msg::Header {
    /// A header with the given stamp (ns since the clock's epoch) and frame.
    pub fn new(stamp_ns: i64, frame_id: &str) -> Self {
        Self {
            stamp: builtin_interfaces::msg::Time::from_nanos(stamp_ns),
            frame_id: frame_id.to_string(),
        }
    }
}
