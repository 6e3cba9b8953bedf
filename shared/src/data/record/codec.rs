//! The recording's encoding of one sample: its fields in declaration order, each little-endian
//! at its own fixed width (u8 1 byte, u32 4, u64 8, f64 8 — IEEE 754 bits as they are), arrays as
//! their elements, no padding, no lengths. Every sample of a type therefore has the same size,
//! and a field is found at a fixed offset: the [`Schema`] names each one.
//!
//! It goes through serde (the messages derive it) rather than copying the `#[repr(C)]` bytes:
//! the structs have padding, whose bytes are not defined.

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};
use serde::ser::{self, Serialize};
use std::fmt;

/// A value the encoding does not carry (only fixed-width numbers, structs and arrays).
#[derive(Debug, Clone, PartialEq)]
pub struct CodecError(pub String);

impl fmt::Display for CodecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CodecError {}

impl ser::Error for CodecError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CodecError(msg.to_string())
    }
}

impl de::Error for CodecError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CodecError(msg.to_string())
    }
}

/// The scalar kinds a field can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    U8,
    U32,
    U64,
    F64,
}

impl Kind {
    pub fn width(self) -> usize {
        match self {
            Kind::U8 => 1,
            Kind::U32 => 4,
            Kind::U64 | Kind::F64 => 8,
        }
    }

    /// The field's value at the start of `bytes`, as a number (u64 above 2⁵³ rounds).
    pub fn read(self, bytes: &[u8]) -> f64 {
        match self {
            Kind::U8 => f64::from(bytes[0]),
            Kind::U32 => f64::from(u32::from_le_bytes(bytes[..4].try_into().expect("4 bytes"))),
            Kind::U64 => u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as f64,
            Kind::F64 => f64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")),
        }
    }
}

/// One scalar field of an encoded sample: its dotted name (`header.tick`, `torques[3]`,
/// `foot_targets[1][2]`), kind and byte offset.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Field {
    pub name: String,
    pub kind: Kind,
    pub offset: usize,
}

/// Every scalar field of a type, in order.
pub type Schema = Vec<Field>;

/// Encode `value` into `out` (cleared first).
pub fn encode<T: Serialize>(value: &T, out: &mut Vec<u8>) -> Result<(), CodecError> {
    out.clear();
    value.serialize(&mut Encoder { out, schema: None, path: Vec::new() })
}

/// The schema of `T`, from an encoding of `value` (any value: the layout does not depend on it).
pub fn schema_of<T: Serialize>(value: &T) -> Result<Schema, CodecError> {
    let mut out = Vec::new();
    let mut schema = Vec::new();
    value.serialize(&mut Encoder { out: &mut out, schema: Some(&mut schema), path: Vec::new() })?;
    Ok(schema)
}

/// Decode one `T` from exactly `bytes`.
pub fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, CodecError> {
    let mut d = Decoder { bytes, at: 0 };
    let value = T::deserialize(&mut d)?;
    if d.at != bytes.len() {
        return Err(CodecError(format!("{} bytes left over after the value ({} read)", bytes.len() - d.at, d.at)));
    }
    Ok(value)
}

enum Segment {
    Name(&'static str),
    Index(usize),
}

struct Encoder<'a> {
    out: &'a mut Vec<u8>,
    schema: Option<&'a mut Schema>,
    path: Vec<Segment>,
}

impl Encoder<'_> {
    #[inline(always)]
    fn scalar(&mut self, kind: Kind, bytes: &[u8]) {
        if self.schema.is_none() {
            self.out.extend_from_slice(bytes);
            return;
        }
        if let Some(schema) = self.schema.as_deref_mut() {
            let mut name = String::new();
            for s in &self.path {
                match s {
                    Segment::Name(n) if name.is_empty() => name.push_str(n),
                    Segment::Name(n) => {
                        name.push('.');
                        name.push_str(n);
                    }
                    Segment::Index(i) => name.push_str(&format!("[{i}]")),
                }
            }
            schema.push(Field { name, kind, offset: self.out.len() });
        }
        self.out.extend_from_slice(bytes);
    }

    fn unsupported(what: &str) -> CodecError {
        CodecError(format!("the recording's encoding has no {what} (fixed-width numbers, structs and arrays only)"))
    }
}

/// A struct's or an array's fields in turn; an array's index is the last path segment.
struct Compound<'e, 'a> {
    encoder: &'e mut Encoder<'a>,
    index: usize,
}

impl<'b, 'a> ser::Serializer for &'b mut Encoder<'a> {
    type Ok = ();
    type Error = CodecError;
    type SerializeSeq = ser::Impossible<(), CodecError>;
    type SerializeTuple = Compound<'b, 'a>;
    type SerializeTupleStruct = ser::Impossible<(), CodecError>;
    type SerializeTupleVariant = ser::Impossible<(), CodecError>;
    type SerializeMap = ser::Impossible<(), CodecError>;
    type SerializeStruct = Compound<'b, 'a>;
    type SerializeStructVariant = ser::Impossible<(), CodecError>;

    #[inline(always)]
    fn serialize_u8(self, v: u8) -> Result<(), CodecError> {
        self.scalar(Kind::U8, &[v]);
        Ok(())
    }
    #[inline(always)]
    fn serialize_u32(self, v: u32) -> Result<(), CodecError> {
        self.scalar(Kind::U32, &v.to_le_bytes());
        Ok(())
    }
    #[inline(always)]
    fn serialize_u64(self, v: u64) -> Result<(), CodecError> {
        self.scalar(Kind::U64, &v.to_le_bytes());
        Ok(())
    }
    #[inline(always)]
    fn serialize_f64(self, v: f64) -> Result<(), CodecError> {
        self.scalar(Kind::F64, &v.to_le_bytes());
        Ok(())
    }
    fn serialize_tuple(self, _len: usize) -> Result<Self::SerializeTuple, CodecError> {
        Ok(Compound { encoder: self, index: 0 })
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<Self::SerializeStruct, CodecError> {
        Ok(Compound { encoder: self, index: 0 })
    }

    fn serialize_bool(self, _: bool) -> Result<(), CodecError> {
        Err(Encoder::unsupported("bool"))
    }
    fn serialize_i8(self, _: i8) -> Result<(), CodecError> {
        Err(Encoder::unsupported("i8"))
    }
    fn serialize_i16(self, _: i16) -> Result<(), CodecError> {
        Err(Encoder::unsupported("i16"))
    }
    fn serialize_i32(self, _: i32) -> Result<(), CodecError> {
        Err(Encoder::unsupported("i32"))
    }
    fn serialize_i64(self, _: i64) -> Result<(), CodecError> {
        Err(Encoder::unsupported("i64"))
    }
    fn serialize_u16(self, _: u16) -> Result<(), CodecError> {
        Err(Encoder::unsupported("u16"))
    }
    fn serialize_f32(self, _: f32) -> Result<(), CodecError> {
        Err(Encoder::unsupported("f32"))
    }
    fn serialize_char(self, _: char) -> Result<(), CodecError> {
        Err(Encoder::unsupported("char"))
    }
    fn serialize_str(self, _: &str) -> Result<(), CodecError> {
        Err(Encoder::unsupported("string"))
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<(), CodecError> {
        Err(Encoder::unsupported("byte string"))
    }
    fn serialize_none(self) -> Result<(), CodecError> {
        Err(Encoder::unsupported("option"))
    }
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<(), CodecError> {
        Err(Encoder::unsupported("option"))
    }
    fn serialize_unit(self) -> Result<(), CodecError> {
        Err(Encoder::unsupported("unit"))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), CodecError> {
        Err(Encoder::unsupported("unit struct"))
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), CodecError> {
        Err(Encoder::unsupported("enum"))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Result<(), CodecError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), CodecError> {
        Err(Encoder::unsupported("enum"))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self::SerializeSeq, CodecError> {
        Err(Encoder::unsupported("variable-length sequence"))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeTupleStruct, CodecError> {
        Err(Encoder::unsupported("tuple struct"))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, CodecError> {
        Err(Encoder::unsupported("enum"))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, CodecError> {
        Err(Encoder::unsupported("map"))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, CodecError> {
        Err(Encoder::unsupported("enum"))
    }
}

impl ser::SerializeTuple for Compound<'_, '_> {
    type Ok = ();
    type Error = CodecError;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, value: &T) -> Result<(), CodecError> {
        // The path only names fields for a schema: an encoding per tick skips it.
        if self.encoder.schema.is_none() {
            return value.serialize(&mut *self.encoder);
        }
        self.encoder.path.push(Segment::Index(self.index));
        self.index += 1;
        let r = value.serialize(&mut *self.encoder);
        self.encoder.path.pop();
        r
    }
    fn end(self) -> Result<(), CodecError> {
        Ok(())
    }
}

impl ser::SerializeStruct for Compound<'_, '_> {
    type Ok = ();
    type Error = CodecError;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, value: &T) -> Result<(), CodecError> {
        if self.encoder.schema.is_none() {
            return value.serialize(&mut *self.encoder);
        }
        self.encoder.path.push(Segment::Name(key));
        let r = value.serialize(&mut *self.encoder);
        self.encoder.path.pop();
        r
    }
    fn end(self) -> Result<(), CodecError> {
        Ok(())
    }
}

struct Decoder<'b> {
    bytes: &'b [u8],
    at: usize,
}

impl Decoder<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], CodecError> {
        let end = self.at + N;
        let Some(slice) = self.bytes.get(self.at..end) else {
            return Err(CodecError(format!(
                "the value needs more than its {} bytes (a field at byte {} wants {N})",
                self.bytes.len(),
                self.at
            )));
        };
        self.at = end;
        Ok(slice.try_into().expect("N bytes"))
    }
}

/// `len` elements or fields in turn.
struct Fixed<'d, 'b> {
    decoder: &'d mut Decoder<'b>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Fixed<'_, '_> {
    type Error = CodecError;
    fn next_element_seed<S: DeserializeSeed<'de>>(&mut self, seed: S) -> Result<Option<S::Value>, CodecError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.decoder).map(Some)
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

impl<'de> de::Deserializer<'de> for &mut Decoder<'_> {
    type Error = CodecError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, CodecError> {
        Err(CodecError("the recording's encoding is not self-describing: the type must be known".into()))
    }
    fn deserialize_u8<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_u8(self.take::<1>()?[0])
    }
    fn deserialize_u32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_u32(u32::from_le_bytes(self.take()?))
    }
    fn deserialize_u64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_u64(u64::from_le_bytes(self.take()?))
    }
    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, CodecError> {
        v.visit_f64(f64::from_le_bytes(self.take()?))
    }
    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, CodecError> {
        v.visit_seq(Fixed { decoder: self, left: len })
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, CodecError> {
        v.visit_seq(Fixed { decoder: self, left: fields.len() })
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _: &'static str, v: V) -> Result<V::Value, CodecError> {
        v.visit_newtype_struct(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u16 u128 f32 char str string bytes byte_buf option unit unit_struct
        seq tuple_struct map enum identifier ignored_any
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::{Command, Estimate, Header, Sensors, Setpoint, VelocityCommand};

    fn round_trip<T: Serialize + serde::de::DeserializeOwned + PartialEq + fmt::Debug>(value: T, size: usize) {
        let mut bytes = Vec::new();
        encode(&value, &mut bytes).unwrap();
        assert_eq!(bytes.len(), size, "{value:?}");
        let schema = schema_of(&value).unwrap();
        let last = schema.last().unwrap();
        assert_eq!(last.offset + last.kind.width(), size);
        assert_eq!(decode::<T>(&bytes).unwrap(), value);
    }

    #[test]
    fn every_message_round_trips_at_its_fixed_size_bit_for_bit() {
        let header = Header { seq: 7, tick: 8, sim_time: 0.008, send_time_ns: u64::MAX };
        let mut sensors = Sensors { header, contacts: [1, 0, 1, 1], drives_damping_ticks: 3, ..Default::default() };
        sensors.joint_angles[11] = -0.1 + f64::EPSILON;
        sensors.gyro[2] = f64::MIN_POSITIVE / 2.0; // a subnormal keeps its bits
                                                   // Header 32, 30 f64, 4 u8, a u32.
        round_trip(sensors, 32 + 30 * 8 + 4 + 4);
        round_trip(Estimate { header, body_height: 0.19, ..Default::default() }, 32 + 17 * 8 + 4 + 4 + 48);
        let mut command = Command { header, mode: 2, answers_sensors_seq: 99, ..Default::default() };
        command.torques[5] = 1.5;
        // No padding between mode (u32) and answers_sensors_seq (u64), unlike the struct in memory.
        round_trip(command, 32 + 12 * 8 + 4 + 8 + 48);
        assert!(32 + 12 * 8 + 4 + 8 + 48 < std::mem::size_of::<Command>());
        round_trip(
            Setpoint { header, phase: 0.25, swing: [1, 0, 0, 1], command_stand: 1, ..Default::default() },
            encoded_len(&Setpoint::default()),
        );
        round_trip(VelocityCommand { header, vx: 0.1, stand: 1, ..Default::default() }, 32 + 24 + 1);
    }

    fn encoded_len<T: Serialize>(v: &T) -> usize {
        let mut b = Vec::new();
        encode(v, &mut b).unwrap();
        b.len()
    }

    #[test]
    fn the_schema_names_each_scalar_at_its_offset() {
        let schema = schema_of(&Command::default()).unwrap();
        let names: Vec<&str> = schema.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(&names[..5], ["header.seq", "header.tick", "header.sim_time", "header.send_time_ns", "torques[0]"]);
        let mode = schema.iter().find(|f| f.name == "mode").unwrap();
        assert_eq!((mode.kind, mode.offset), (Kind::U32, 32 + 96));
        let stamps = schema.iter().find(|f| f.name == "chain.sent_ns[2]").unwrap();
        assert_eq!(stamps.kind, Kind::U64);
        let setpoint = schema_of(&Setpoint::default()).unwrap();
        assert!(setpoint.iter().any(|f| f.name == "foot_targets[3][2]" && f.kind == Kind::F64));
    }

    #[test]
    fn short_or_long_bytes_are_errors_not_panics() {
        let mut bytes = Vec::new();
        encode(&VelocityCommand::default(), &mut bytes).unwrap();
        assert!(decode::<VelocityCommand>(&bytes[..bytes.len() - 1]).unwrap_err().0.contains("needs more than"));
        bytes.push(0);
        assert!(decode::<VelocityCommand>(&bytes).unwrap_err().0.contains("left over"));
    }
}
