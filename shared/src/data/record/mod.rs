//! The control-path recording: the Sensors, Estimate, Setpoint and Command streams (and the live
//! velocity commands the planner applied) as they were published, one file per stream in
//! `RUN_DIR/record/<stream>.qrec`, for `quadvtc replay`.
//!
//! A file (format version 1, all integers little-endian; `docs/recording.md`):
//! - bytes 0–7: the magic `QVTCREC\0`; 8–11: the format version (u32); 12–15: the length `H` of
//!   the stream header (u32);
//! - `H` bytes of JSON, the [`StreamHeader`]: the stream, its type's name, the size of one
//!   payload and of one record, and every field with its kind and offset;
//! - then records, each `record_size` bytes: the payload ([`codec`]: the fields in order, fixed
//!   width, no padding) and its CRC-32 (IEEE, u32) — a flipped bit is found at its record.
//!
//! A writer appends through a buffer; a file is readable up to its last whole record at any
//! moment, and a restarted process carries on at the end of its predecessor's last whole record.

pub mod codec;

use crate::data::background::{Background, Encode, Plain};
use crate::data::messages::{Command, Estimate, Sensors, Setpoint, Stamped, VelocityCommand};
use codec::{Field, Schema};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::fmt;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub const MAGIC: [u8; 8] = *b"QVTCREC\0";
/// The format this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
/// Where a run's recording lives, inside its directory.
pub const FOLDER: &str = "record";
/// The magic, the version and the header length.
const PREFIX_BYTES: usize = 16;

/// A message type that is recorded: its stream (file) name and type name.
pub trait Recorded: Stamped + Serialize + DeserializeOwned + Plain {
    /// The file's stem and the stream's name (`sensors`).
    const STREAM: &'static str;
    /// The type's name, as its iceoryx2 type name (`quadvtc::Sensors`).
    const TYPE_NAME: &'static str;
}

macro_rules! recorded {
    ($($t:ty => $stream:expr, $name:expr);* $(;)?) => {$(
        // SAFETY: `#[repr(C)]` messages of numbers and arrays of numbers (iceoryx2's
        // `ZeroCopySend`, which already asks as much of them).
        unsafe impl Plain for $t {}
        impl Recorded for $t {
            const STREAM: &'static str = $stream;
            const TYPE_NAME: &'static str = $name;
        }
    )*};
}

recorded!(
    Sensors => "sensors", "quadvtc::Sensors";
    Estimate => "estimate", "quadvtc::Estimate";
    Setpoint => "setpoint", "quadvtc::Setpoint";
    Command => "command", "quadvtc::Command";
    VelocityCommand => "velocity_command", "quadvtc::VelocityCommand";
);

/// What a stream file says about itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StreamHeader {
    pub stream: String,
    pub type_name: String,
    /// Bytes of one encoded sample.
    pub payload_size: usize,
    /// Bytes of one record: the payload and its checksum.
    pub record_size: usize,
    pub checksum: String,
    /// The process that wrote it (`physics`, `estimator`, …, `replay`).
    pub writer: String,
    pub fields: Schema,
}

impl StreamHeader {
    fn of<T: Recorded>(writer: &str) -> StreamHeader {
        let fields = codec::schema_of(&T::default()).expect("every recorded message encodes");
        let payload_size = fields.last().map(|f| f.offset + f.kind.width()).unwrap_or(0);
        StreamHeader {
            stream: T::STREAM.into(),
            type_name: T::TYPE_NAME.into(),
            payload_size,
            record_size: payload_size + 4,
            checksum: "crc32-ieee".into(),
            writer: writer.into(),
            fields,
        }
    }

    /// Whether a file with this header holds `T` as this build encodes it.
    fn holds<T: Recorded>(&self) -> bool {
        let mine = StreamHeader::of::<T>(&self.writer);
        self.type_name == mine.type_name && self.payload_size == mine.payload_size && self.fields == mine.fields
    }

    /// Fields whose value is a wall-clock stamp (send times, the chain's stamps): they differ
    /// between any two runs and are left out of "identical".
    pub fn is_stamp(field: &Field) -> bool {
        field.name == "header.send_time_ns" || field.name.starts_with("chain.")
    }
}

/// A recording that cannot be written or read; each names the file (and the offset).
#[derive(Debug)]
pub enum RecordError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    NotARecording {
        path: PathBuf,
    },
    Version {
        path: PathBuf,
        found: u32,
    },
    Header {
        path: PathBuf,
        problem: String,
    },
    /// The file holds another type, or this type as another build encoded it.
    Type {
        path: PathBuf,
        found: String,
        expected: &'static str,
    },
    Truncated {
        path: PathBuf,
        offset: u64,
        record_size: usize,
        left: u64,
    },
    Checksum {
        path: PathBuf,
        record: u64,
        offset: u64,
    },
    Decode {
        path: PathBuf,
        record: u64,
        offset: u64,
        problem: String,
    },
}

impl fmt::Display for RecordError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecordError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            RecordError::NotARecording { path } => write!(f, "{}: not a quadvtc recording (the file does not begin with QVTCREC)", path.display()),
            RecordError::Version { path, found } => write!(f, "{}: format version {found}; this quadvtc reads version {FORMAT_VERSION} (replay it with the quadvtc that recorded it)", path.display()),
            RecordError::Header { path, problem } => write!(f, "{}: the stream header (offset {PREFIX_BYTES}) is unreadable: {problem}", path.display()),
            RecordError::Type { path, found, expected } if found == expected => write!(f, "{}: holds {found} with other fields than this quadvtc's (recorded by a build before the message changed); replay it with the quadvtc that recorded it", path.display()),
            RecordError::Type { path, found, expected } => write!(f, "{}: holds {found}, not {expected} as this quadvtc encodes it", path.display()),
            RecordError::Truncated { path, offset, record_size, left } => write!(f, "{}: truncated at offset {offset}: a record is {record_size} bytes, {left} are left", path.display()),
            RecordError::Checksum { path, record, offset } => write!(f, "{}: record {record} at offset {offset} is corrupt (its checksum does not match)", path.display()),
            RecordError::Decode { path, record, offset, problem } => write!(f, "{}: record {record} at offset {offset}: {problem}", path.display()),
        }
    }
}

impl std::error::Error for RecordError {}

fn io(path: &Path) -> impl Fn(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io { path: path.to_path_buf(), source }
}

/// What a ring of `T`'s stream holds (see [`crate::data::leftovers`]).
pub fn kind<T: Recorded>() -> String {
    format!("qrec:{}", T::STREAM)
}

/// How a record of `T` is written: its payload ([`codec`]) and the payload's CRC-32.
pub fn encoder<T: Recorded>() -> Encode<T> {
    let mut payload = Vec::new();
    Box::new(move |value: &T, out: &mut dyn Write| {
        codec::encode(value, &mut payload).expect("every recorded message encodes");
        let crc = crc32fast::hash(&payload);
        payload.extend_from_slice(&crc.to_le_bytes());
        out.write_all(&payload)
    })
}

/// The file of `stream` in the run directory `dir`.
pub fn stream_path(dir: &Path, stream: &str) -> PathBuf {
    dir.join(FOLDER).join(format!("{stream}.qrec"))
}

/// Appends samples of `T` to its stream file.
pub struct Recorder<T: Recorded> {
    path: PathBuf,
    /// Encoded and written by a thread of its own, off the control loop's CPUs.
    out: Background<T>,
    records: u64,
}

impl<T: Recorded> Recorder<T> {
    /// The stream's file in the run directory `dir`, written by `writer`: a new file, or, with
    /// `carry_on` (a restarted process), the existing one from its last whole record.
    pub fn create(dir: &Path, writer: &str, carry_on: bool) -> Result<Self, RecordError> {
        let path = stream_path(dir, T::STREAM);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io(&path))?;
        }
        let header = StreamHeader::of::<T>(writer);
        if carry_on {
            // What the predecessor had handed over and not yet written, first.
            crate::data::drain::drain_file_as::<T>(&path, &kind::<T>(), encoder::<T>())
                .map_err(|e| RecordError::Io { path: path.clone(), source: std::io::Error::other(e.to_string()) })?;
        }
        let existing = carry_on && path.metadata().map(|m| m.len() > 0).unwrap_or(false);
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .read(true)
            .write(true)
            .truncate(!existing)
            .open(&path)
            .map_err(io(&path))?;
        let records = if existing {
            let (found, data_offset) = read_header(&mut file, &path)?;
            if !found.holds::<T>() {
                return Err(RecordError::Type { path, found: found.type_name, expected: T::TYPE_NAME });
            }
            let len = file.metadata().map_err(io(&path))?.len();
            let records = (len - data_offset) / found.record_size as u64;
            file.set_len(data_offset + records * found.record_size as u64).map_err(io(&path))?;
            file.seek(SeekFrom::End(0)).map_err(io(&path))?;
            records
        } else {
            let json = serde_json::to_vec(&header).expect("the header serialises");
            let mut prefix = Vec::with_capacity(PREFIX_BYTES + json.len());
            prefix.extend_from_slice(&MAGIC);
            prefix.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
            prefix.extend_from_slice(&(json.len() as u32).to_le_bytes());
            prefix.extend_from_slice(&json);
            file.write_all(&prefix).map_err(io(&path))?;
            0
        };
        let out = Background::new(file, path.clone(), &kind::<T>(), encoder::<T>()).map_err(io(&path))?;
        Ok(Recorder { path, out, records })
    }

    /// Append one sample (as it was published).
    pub fn write(&mut self, value: &T) -> Result<(), RecordError> {
        self.out.push(*value).map_err(io(&self.path))?;
        self.records += 1;
        Ok(())
    }

    /// Records written to the file so far (a restart's included).
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Write out what is buffered and wait for it (the end of the run; nothing can be written
    /// afterwards).
    pub fn finish(&mut self) -> Result<(), RecordError> {
        self.out.finish().map_err(io(&self.path))
    }
}

fn read_header(file: &mut std::fs::File, path: &Path) -> Result<(StreamHeader, u64), RecordError> {
    let mut prefix = [0u8; PREFIX_BYTES];
    file.seek(SeekFrom::Start(0)).map_err(io(path))?;
    let got = read_up_to(file, &mut prefix).map_err(io(path))?;
    if got < 8 || prefix[..8] != MAGIC {
        return Err(RecordError::NotARecording { path: path.to_path_buf() });
    }
    if got < PREFIX_BYTES {
        return Err(RecordError::Truncated {
            path: path.to_path_buf(),
            offset: 8,
            record_size: PREFIX_BYTES,
            left: got as u64 - 8,
        });
    }
    let version = u32::from_le_bytes(prefix[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(RecordError::Version { path: path.to_path_buf(), found: version });
    }
    let len = u32::from_le_bytes(prefix[12..16].try_into().expect("4 bytes")) as usize;
    let mut json = vec![0u8; len];
    if read_up_to(file, &mut json).map_err(io(path))? < len {
        return Err(RecordError::Header {
            path: path.to_path_buf(),
            problem: format!("the file ends inside its {len}-byte header"),
        });
    }
    let header: StreamHeader = serde_json::from_slice(&json)
        .map_err(|e| RecordError::Header { path: path.to_path_buf(), problem: e.to_string() })?;
    if header.record_size != header.payload_size + 4 || header.payload_size == 0 {
        return Err(RecordError::Header {
            path: path.to_path_buf(),
            problem: format!("record size {} for a {}-byte payload", header.record_size, header.payload_size),
        });
    }
    Ok((header, (PREFIX_BYTES + len) as u64))
}

fn read_up_to(file: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..])? {
            0 => break,
            n => got += n,
        }
    }
    Ok(got)
}

/// A whole stream file, checked: its header and each record's payload bytes.
#[derive(Debug, Clone)]
pub struct StreamFile {
    pub path: PathBuf,
    pub header: StreamHeader,
    data_offset: u64,
    data: Vec<u8>,
}

impl StreamFile {
    /// Read and check `path`: the magic, the version, the header, every record's length and
    /// checksum. Any fault is an error naming the file and the offset.
    pub fn open(path: &Path) -> Result<StreamFile, RecordError> {
        Self::read(path, false).map(|(file, _)| file)
    }

    /// [`StreamFile::open`] for a file whose writer may have died in the middle of a record: it
    /// is read up to its last whole record, and the bytes after it are counted, not refused.
    /// A corrupt record is still an error.
    pub fn open_up_to_cut(path: &Path) -> Result<(StreamFile, u64), RecordError> {
        Self::read(path, true)
    }

    fn read(path: &Path, up_to_cut: bool) -> Result<(StreamFile, u64), RecordError> {
        let mut file = std::fs::File::open(path).map_err(io(path))?;
        let (header, data_offset) = read_header(&mut file, path)?;
        let mut data = Vec::new();
        file.read_to_end(&mut data).map_err(io(path))?;
        let size = header.record_size;
        let whole = data.len() / size;
        let dropped = (data.len() % size) as u64;
        if dropped != 0 && !up_to_cut {
            let offset = data_offset + (whole * size) as u64;
            return Err(RecordError::Truncated { path: path.to_path_buf(), offset, record_size: size, left: dropped });
        }
        data.truncate(whole * size);
        let file = StreamFile { path: path.to_path_buf(), header, data_offset, data };
        for k in 0..whole {
            let record = &file.data[k * size..(k + 1) * size];
            let (payload, crc) = record.split_at(size - 4);
            if crc32fast::hash(payload).to_le_bytes() != crc {
                return Err(RecordError::Checksum {
                    path: path.to_path_buf(),
                    record: k as u64,
                    offset: file.offset_of(k),
                });
            }
        }
        Ok((file, dropped))
    }

    pub fn len(&self) -> usize {
        self.data.len() / self.header.record_size
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The file offset of record `k`.
    pub fn offset_of(&self, k: usize) -> u64 {
        self.data_offset + (k * self.header.record_size) as u64
    }

    /// Record `k`'s payload.
    pub fn payload(&self, k: usize) -> &[u8] {
        let size = self.header.record_size;
        &self.data[k * size..(k + 1) * size - 4]
    }

    /// Every record decoded as `T` (the file must hold `T`).
    pub fn samples<T: Recorded>(&self) -> Result<Vec<T>, RecordError> {
        if !self.header.holds::<T>() {
            return Err(RecordError::Type {
                path: self.path.clone(),
                found: self.header.type_name.clone(),
                expected: T::TYPE_NAME,
            });
        }
        (0..self.len())
            .map(|k| {
                codec::decode(self.payload(k)).map_err(|e| RecordError::Decode {
                    path: self.path.clone(),
                    record: k as u64,
                    offset: self.offset_of(k),
                    problem: e.0,
                })
            })
            .collect()
    }

    /// The value of `field` in record `k`.
    pub fn value(&self, k: usize, field: &Field) -> f64 {
        field.kind.read(&self.payload(k)[field.offset..])
    }

    /// The tick of record `k` (`header.tick`).
    pub fn tick(&self, k: usize) -> u64 {
        u64::from_le_bytes(self.payload(k)[8..16].try_into().expect("8 bytes"))
    }

    /// The sequence number of record `k` (`header.seq`: from 0 in each incarnation of its writer).
    pub fn seq(&self, k: usize) -> u64 {
        u64::from_le_bytes(self.payload(k)[0..8].try_into().expect("8 bytes"))
    }

    /// The last tick each incarnation of the writer recorded, in order: a restarted writer
    /// carries the file on with its sequence numbers from 0 again.
    pub fn last_tick_per_incarnation(&self) -> Vec<u64> {
        let mut out = Vec::new();
        for k in 0..self.len() {
            if k > 0 && self.seq(k) <= self.seq(k - 1) {
                out.push(self.tick(k - 1));
            }
        }
        if !self.is_empty() {
            out.push(self.tick(self.len() - 1));
        }
        out
    }
}

/// Every stream of the control path, written by one process (the in-process stack, a replay).
pub struct ControlPathRecorder {
    pub sensors: Recorder<Sensors>,
    pub estimate: Recorder<Estimate>,
    pub setpoint: Recorder<Setpoint>,
    pub command: Recorder<Command>,
    pub velocity_command: Recorder<VelocityCommand>,
}

impl ControlPathRecorder {
    pub fn create(dir: &Path, writer: &str) -> Result<Self, RecordError> {
        Ok(ControlPathRecorder {
            sensors: Recorder::create(dir, writer, false)?,
            estimate: Recorder::create(dir, writer, false)?,
            setpoint: Recorder::create(dir, writer, false)?,
            command: Recorder::create(dir, writer, false)?,
            velocity_command: Recorder::create(dir, writer, false)?,
        })
    }

    pub fn finish(&mut self) -> Result<(), RecordError> {
        self.sensors.finish()?;
        self.estimate.finish()?;
        self.setpoint.finish()?;
        self.command.finish()?;
        self.velocity_command.finish()
    }
}

/// `T`'s stream of the recording in `dir`.
pub fn read<T: Recorded>(dir: &Path) -> Result<Vec<T>, RecordError> {
    StreamFile::open(&stream_path(dir, T::STREAM))?.samples()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::Header;

    fn sample(tick: u64) -> Sensors {
        let mut s = Sensors {
            header: Header { seq: tick, tick, sim_time: tick as f64 * 1e-3, send_time_ns: 5 },
            ..Default::default()
        };
        s.joint_angles[3] = 0.1 * tick as f64;
        s
    }

    fn written(dir: &Path, ticks: std::ops::Range<u64>, carry_on: bool) -> u64 {
        let mut r = Recorder::<Sensors>::create(dir, "physics", carry_on).unwrap();
        for t in ticks {
            r.write(&sample(t)).unwrap();
        }
        r.finish().unwrap();
        r.records()
    }

    #[test]
    fn a_stream_reads_back_as_written_and_a_restart_carries_on() {
        let dir = tempdir();
        written(&dir, 0..10, false);
        // A restarted writer after a cut mid-record: the partial record goes, the rest stays.
        let path = stream_path(&dir, "sensors");
        let len = path.metadata().unwrap().len();
        std::fs::OpenOptions::new().write(true).open(&path).unwrap().set_len(len - 7).unwrap();
        assert_eq!(written(&dir, 9..12, true), 12);
        let back: Vec<Sensors> = read(&dir).unwrap();
        let ticks: Vec<u64> = back.iter().map(|s| s.header.tick).collect();
        assert_eq!(ticks, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]);
        assert_eq!(back[11], sample(11));
        let file = StreamFile::open(&path).unwrap();
        assert_eq!(file.header.writer, "physics");
        assert_eq!(file.tick(4), 4);
        let field = file.header.fields.iter().find(|f| f.name == "joint_angles[3]").unwrap();
        assert_eq!(file.value(2, field), 0.2);
    }

    #[test]
    fn each_incarnation_of_a_restarted_writer_ends_where_its_sequence_numbers_start_again() {
        let dir = tempdir();
        let stamped = |seq: u64, tick: u64| Sensors {
            header: Header { seq, tick, sim_time: 0.0, send_time_ns: 0 },
            ..Default::default()
        };
        let mut r = Recorder::<Sensors>::create(&dir, "estimator", false).unwrap();
        for (seq, tick) in [(0, 0), (1, 1), (2, 2), (0, 30), (1, 31), (0, 80)] {
            r.write(&stamped(seq, tick)).unwrap();
        }
        r.finish().unwrap();
        let file = StreamFile::open(&stream_path(&dir, "sensors")).unwrap();
        assert_eq!(file.last_tick_per_incarnation(), [2, 31, 80]);
        assert_eq!((file.seq(3), file.tick(3)), (0, 30));
    }

    #[test]
    fn a_truncated_corrupt_foreign_or_newer_file_is_an_error_naming_file_and_offset() {
        let dir = tempdir();
        written(&dir, 0..4, false);
        let path = stream_path(&dir, "sensors");
        let bytes = std::fs::read(&path).unwrap();
        let size = StreamHeader::of::<Sensors>("x").record_size;
        let data_offset = bytes.len() - 4 * size;

        std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
        let e = StreamFile::open(&path).unwrap_err().to_string();
        assert!(
            e.contains("sensors.qrec")
                && e.contains(&format!("truncated at offset {}", data_offset + 3 * size))
                && e.contains(&format!("{} are left", size - 10)),
            "{e}"
        );
        let (cut, dropped) = StreamFile::open_up_to_cut(&path).unwrap();
        assert_eq!((cut.len(), dropped), (3, (size - 10) as u64), "read up to the last whole record");

        let mut flipped = bytes.clone();
        flipped[data_offset + 2 * size + 40] ^= 1;
        std::fs::write(&path, &flipped).unwrap();
        let e = StreamFile::open(&path).unwrap_err().to_string();
        assert!(e.contains(&format!("record 2 at offset {}", data_offset + 2 * size)) && e.contains("corrupt"), "{e}");

        let mut newer = bytes.clone();
        newer[8] = 2;
        std::fs::write(&path, &newer).unwrap();
        assert!(StreamFile::open(&path)
            .unwrap_err()
            .to_string()
            .contains("format version 2; this quadvtc reads version 1"));

        std::fs::write(&path, b"tick,time_s\n").unwrap();
        assert!(StreamFile::open(&path).unwrap_err().to_string().contains("not a quadvtc recording"));

        std::fs::write(&path, &bytes).unwrap();
        let e = StreamFile::open(&path).unwrap().samples::<Command>().unwrap_err().to_string();
        assert!(e.contains("holds quadvtc::Sensors, not quadvtc::Command"), "{e}");
    }

    fn tempdir() -> PathBuf {
        use std::sync::atomic::{AtomicU32, Ordering};
        static N: AtomicU32 = AtomicU32::new(0);
        let dir = std::env::temp_dir().join(format!(
            "quadvtc-record-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }
}
