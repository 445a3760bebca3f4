//! The run log: a versioned header with the full config, then one frame per
//! message with its time.
//!
//! ```text
//! header  "MCUELOG\0" | u16 format version | u16 minimum reader version | u32 0
//!         | u32 config length | config (UTF-8 TOML)
//! frame   u8 kind | 3 bytes 0 | u64 time_ns | u32 payload length | payload
//!         | u32 CRC-32 of everything before it in the frame (format 4 on)
//! ```
//!
//! Integers are little-endian; payloads are fixed-int bincode of the message. The
//! frame's time is when the pipeline used the message (its control tick); the
//! message's own `time_ns` is its source's time. A reader accepts any file whose
//! minimum reader version it meets.
//!
//! Format 3 added `source_state` and `reserved` to the end of `AircraftMotion`
//! (128 bytes); format 2 files, whose motion frames are 120 bytes, read as a
//! running source. Format 4 added the checksum per frame (CRC-32, the IEEE
//! polynomial of zlib and PNG), so a flipped bit is found, not read.

use std::io::{Read, Write};

use crate::{ActuatorCommand, AircraftMotion, LegFeedback, PlatformReference, Telemetry};

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"MCUELOG\0";
/// The format this code writes.
pub const FORMAT_VERSION: u16 = 4;
/// The oldest reader that can read what this code writes.
pub const MIN_READER_VERSION: u16 = 4;
/// The oldest format this code reads (version 1 had a shorter `PlatformReference`).
pub const OLDEST_READABLE: u16 = 2;
/// Largest config or payload accepted (bytes), so a corrupt length cannot
/// exhaust memory.
pub const MAX_BLOCK: u32 = 1 << 20;

/// A recording failure, naming where in the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("recording I/O failed: {0}")]
    Io(#[from] std::io::Error),
    #[error("not a motioncue recording (magic {found:02x?})")]
    BadMagic { found: Vec<u8> },
    #[error("recording needs reader version {needed}; this reader is version {FORMAT_VERSION}")]
    TooNew { needed: u16 },
    #[error(
        "recording has format version {version}; this reader reads {OLDEST_READABLE} to {FORMAT_VERSION}"
    )]
    TooOld { version: u16 },
    #[error("recording is corrupt at byte {offset}: {reason}")]
    Corrupt { offset: u64, reason: String },
    #[error(
        "recording ends inside the frame starting at byte {offset} ({frames} whole frames read)"
    )]
    Truncated { offset: u64, frames: u64 },
}

/// One recorded message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame {
    AircraftMotion(AircraftMotion),
    PlatformReference(PlatformReference),
    ActuatorCommand(ActuatorCommand),
    LegFeedback(LegFeedback),
    Telemetry(Telemetry),
}

impl Frame {
    fn kind(&self) -> u8 {
        match self {
            Frame::AircraftMotion(_) => 1,
            Frame::PlatformReference(_) => 2,
            Frame::ActuatorCommand(_) => 3,
            Frame::LegFeedback(_) => 4,
            Frame::Telemetry(_) => 5,
        }
    }

    /// Encodes into `buffer` without allocating; returns the length.
    fn encode_into(&self, buffer: &mut [u8]) -> Result<usize, bincode::error::EncodeError> {
        let config = bincode::config::standard().with_fixed_int_encoding();
        match self {
            Frame::AircraftMotion(m) => bincode::serde::encode_into_slice(m, buffer, config),
            Frame::PlatformReference(m) => bincode::serde::encode_into_slice(m, buffer, config),
            Frame::ActuatorCommand(m) => bincode::serde::encode_into_slice(m, buffer, config),
            Frame::LegFeedback(m) => bincode::serde::encode_into_slice(m, buffer, config),
            Frame::Telemetry(m) => bincode::serde::encode_into_slice(m, buffer, config),
        }
    }

    /// The message's own time stamp.
    pub fn time_ns(&self) -> u64 {
        match self {
            Frame::AircraftMotion(m) => m.time_ns,
            Frame::PlatformReference(m) => m.time_ns,
            Frame::ActuatorCommand(m) => m.time_ns,
            Frame::LegFeedback(m) => m.time_ns,
            Frame::Telemetry(m) => m.time_ns,
        }
    }

    fn decode(kind: u8, payload: &[u8], version: u16) -> Result<Frame, String> {
        if kind == 1
            && version < 3
            && let Some(completed) = crate::complete_v1_motion(payload)
        {
            return Self::decode(kind, &completed, FORMAT_VERSION);
        }
        fn decode<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T, String> {
            let config = bincode::config::standard().with_fixed_int_encoding();
            let (value, read) =
                bincode::serde::decode_from_slice(payload, config).map_err(|e| e.to_string())?;
            if read != payload.len() {
                return Err(format!(
                    "payload has {} bytes, the message {read}",
                    payload.len()
                ));
            }
            Ok(value)
        }
        match kind {
            1 => decode(payload).map(Frame::AircraftMotion),
            2 => decode(payload).map(Frame::PlatformReference),
            3 => decode(payload).map(Frame::ActuatorCommand),
            4 => decode(payload).map(Frame::LegFeedback),
            5 => decode(payload).map(Frame::Telemetry),
            other => Err(format!("unknown frame kind {other}")),
        }
    }
}

/// Writes a recording.
pub struct RecordingWriter<W: Write> {
    out: W,
}

impl<W: Write> RecordingWriter<W> {
    /// Writes the header with the run's full config.
    pub fn new(mut out: W, config_toml: &str) -> Result<Self, RecordingError> {
        let config = config_toml.as_bytes();
        let length = u32::try_from(config.len())
            .ok()
            .filter(|length| *length <= MAX_BLOCK)
            .ok_or_else(|| RecordingError::Corrupt {
                offset: 0,
                reason: format!("config of {} bytes is over {MAX_BLOCK}", config.len()),
            })?;
        out.write_all(&MAGIC)?;
        out.write_all(&FORMAT_VERSION.to_le_bytes())?;
        out.write_all(&MIN_READER_VERSION.to_le_bytes())?;
        out.write_all(&0u32.to_le_bytes())?;
        out.write_all(&length.to_le_bytes())?;
        out.write_all(config)?;
        Ok(Self { out })
    }

    /// Appends one message at `time_ns`. Allocates nothing.
    pub fn write(&mut self, time_ns: u64, frame: &Frame) -> Result<(), RecordingError> {
        let mut payload = [0u8; 512];
        let length = frame
            .encode_into(&mut payload)
            .map_err(|e| RecordingError::Corrupt {
                offset: 0,
                reason: e.to_string(),
            })?;
        let mut head = [0u8; 16];
        head[0] = frame.kind();
        head[4..12].copy_from_slice(&time_ns.to_le_bytes());
        head[12..16].copy_from_slice(&(length as u32).to_le_bytes());
        let checksum = frame_checksum(&head, &payload[..length]);
        self.out.write_all(&head)?;
        self.out.write_all(&payload[..length])?;
        self.out.write_all(&checksum.to_le_bytes())?;
        Ok(())
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> Result<W, RecordingError> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// The CRC-32 of a frame's head and payload.
fn frame_checksum(head: &[u8; 16], payload: &[u8]) -> u32 {
    let mut hasher = crc32fast::Hasher::new();
    hasher.update(head);
    hasher.update(payload);
    hasher.finalize()
}

/// Reads a recording frame by frame.
pub struct RecordingReader<R: Read> {
    input: R,
    config: String,
    version: u16,
    offset: u64,
    frames: u64,
}

impl<R: Read> RecordingReader<R> {
    /// Reads and checks the header.
    pub fn open(mut input: R) -> Result<Self, RecordingError> {
        let mut header = [0u8; 20];
        if let Err(error) = input.read_exact(&mut header) {
            return Err(match error.kind() {
                std::io::ErrorKind::UnexpectedEof => RecordingError::BadMagic { found: Vec::new() },
                _ => RecordingError::Io(error),
            });
        }
        if header[..8] != MAGIC {
            return Err(RecordingError::BadMagic {
                found: header[..8].to_vec(),
            });
        }
        let version = u16::from_le_bytes([header[8], header[9]]);
        let needed = u16::from_le_bytes([header[10], header[11]]);
        if needed > FORMAT_VERSION {
            return Err(RecordingError::TooNew { needed });
        }
        if version < OLDEST_READABLE {
            return Err(RecordingError::TooOld { version });
        }
        let length = u32::from_le_bytes([header[16], header[17], header[18], header[19]]);
        if length > MAX_BLOCK {
            return Err(RecordingError::Corrupt {
                offset: 16,
                reason: format!("config length {length} is over {MAX_BLOCK}"),
            });
        }
        let mut config = vec![0u8; length as usize];
        input
            .read_exact(&mut config)
            .map_err(|_| RecordingError::Truncated {
                offset: 20,
                frames: 0,
            })?;
        let config = String::from_utf8(config).map_err(|_| RecordingError::Corrupt {
            offset: 20,
            reason: "config is not UTF-8".into(),
        })?;
        Ok(Self {
            input,
            config,
            version,
            offset: 20 + u64::from(length),
            frames: 0,
        })
    }

    /// The run's config, as recorded.
    pub fn config(&self) -> &str {
        &self.config
    }

    /// The format version the file was written with.
    pub fn version(&self) -> u16 {
        self.version
    }

    /// The next frame and its time, or `None` at the end of the file.
    pub fn next_frame(&mut self) -> Result<Option<(u64, Frame)>, RecordingError> {
        let start = self.offset;
        let mut head = [0u8; 16];
        let mut filled = 0;
        while filled < head.len() {
            let read = self.input.read(&mut head[filled..])?;
            if read == 0 {
                return if filled == 0 {
                    Ok(None)
                } else {
                    Err(RecordingError::Truncated {
                        offset: start,
                        frames: self.frames,
                    })
                };
            }
            filled += read;
        }
        let kind = head[0];
        let time_ns = u64::from_le_bytes(head[4..12].try_into().unwrap_or([0; 8]));
        let length = u32::from_le_bytes(head[12..16].try_into().unwrap_or([0; 4]));
        if length > MAX_BLOCK {
            return Err(RecordingError::Corrupt {
                offset: start,
                reason: format!("payload length {length} is over {MAX_BLOCK}"),
            });
        }
        let mut payload = vec![0u8; length as usize];
        self.input
            .read_exact(&mut payload)
            .map_err(|_| RecordingError::Truncated {
                offset: start,
                frames: self.frames,
            })?;
        let mut checksum_length = 0;
        if self.version >= 4 {
            let mut stored = [0u8; 4];
            self.input
                .read_exact(&mut stored)
                .map_err(|_| RecordingError::Truncated {
                    offset: start,
                    frames: self.frames,
                })?;
            let stored = u32::from_le_bytes(stored);
            let computed = frame_checksum(&head, &payload);
            if stored != computed {
                return Err(RecordingError::Corrupt {
                    offset: start,
                    reason: format!(
                        "frame checksum {stored:08x} does not match its contents ({computed:08x})"
                    ),
                });
            }
            checksum_length = 4;
        }
        let frame = Frame::decode(kind, &payload, self.version).map_err(|reason| {
            RecordingError::Corrupt {
                offset: start,
                reason,
            }
        })?;
        self.offset = start + 16 + u64::from(length) + checksum_length;
        self.frames += 1;
        Ok(Some((time_ns, frame)))
    }
}
