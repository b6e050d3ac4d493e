//! The TFRecord framing of TensorBoard's event files, and the few protobuf fields of the
//! `Event` and `Summary` messages that scalar curves need.
//!
//! A record is `length` (`u64`, little-endian), the masked CRC32C of those 8 bytes, the
//! `length` bytes of data, and the masked CRC32C of the data; the mask is
//! `((crc >> 15) | (crc << 17)) + 0xa282ead8`. The checksum is the `crc32c` crate's
//! (hardware-accelerated where the CPU has it).
//!
//! The messages are encoded by hand: an event of scalars uses five fields of two messages
//! (`Event.wall_time`, `Event.step`, `Event.file_version`, `Event.summary`, and
//! `Summary.Value.tag` / `simple_value`), a few dozen lines of varints and fixed-width
//! numbers here, where a protobuf crate would bring a code generator (or hand-written
//! message structs with derive macros) and its runtime into every build of the library
//! for the same bytes. The encoding is checked by TensorBoard's own reader
//! (`tests/tensorboard.rs`).
//!
//! ```text
//! Event          { double wall_time = 1; int64 step = 2; string file_version = 3; Summary summary = 5; }
//! Summary        { repeated Value value = 1; }
//! Summary.Value  { string tag = 1; float simple_value = 2; }
//! ```

use std::ops::Range;

/// The masked CRC32C of `bytes`, as TFRecord stores it.
pub fn masked_crc(bytes: &[u8]) -> u32 {
    let crc = crc32c::crc32c(bytes);
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// Appends `data` framed as one TFRecord to `out`.
pub fn frame(data: &[u8], out: &mut Vec<u8>) {
    let length = (data.len() as u64).to_le_bytes();
    out.extend_from_slice(&length);
    out.extend_from_slice(&masked_crc(&length).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
}

/// What [`scan`] finds in the bytes of an event file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Scan<'a> {
    /// Every intact record with its byte range (framing included), in order.
    pub records: Vec<(Range<usize>, &'a [u8])>,
    /// The byte ranges between intact records that hold none: damaged records.
    pub damaged: Vec<Range<usize>>,
    /// The start of a last record cut short (the tail a kill in the middle of a write
    /// leaves), if any.
    pub torn: Option<Range<usize>>,
}

/// The intact records of `bytes` and what lies between them. A record whose header or
/// data fails its checksum is damaged: reading resumes at the next offset where an intact
/// record begins, so one damaged record loses nothing else. What follows the last intact
/// record is torn when it is the start of a record cut short (fewer than a header's bytes,
/// or a header whose length runs past the end), and damaged otherwise.
pub fn scan(bytes: &[u8]) -> Scan<'_> {
    let mut found = Scan::default();
    let mut at = 0;
    while at < bytes.len() {
        if let Some(end) = record_at(bytes, at) {
            found.records.push((at..end, &bytes[at + 12..end - 4]));
            at = end;
            continue;
        }
        match (at + 1..bytes.len()).find(|&next| record_at(bytes, next).is_some()) {
            Some(next) => {
                found.damaged.push(at..next);
                at = next;
            }
            None => {
                if cut_short(&bytes[at..]) {
                    found.torn = Some(at..bytes.len());
                } else {
                    found.damaged.push(at..bytes.len());
                }
                break;
            }
        }
    }
    found
}

/// The intact records of `bytes` with their byte ranges (framing included), in order
/// ([`scan`]'s records).
pub fn records(bytes: &[u8]) -> Vec<(Range<usize>, &[u8])> {
    scan(bytes).records
}

/// The end of the intact record that starts at `at`, if one does.
fn record_at(bytes: &[u8], at: usize) -> Option<usize> {
    let header = bytes.get(at..at.checked_add(12)?)?;
    let (length, crc) = header.split_at(8);
    if masked_crc(length).to_le_bytes() != crc {
        return None;
    }
    let length = usize::try_from(u64::from_le_bytes(length.try_into().ok()?)).ok()?;
    let data_end = (at + 12).checked_add(length)?;
    let data = bytes.get(at + 12..data_end)?;
    let crc = bytes.get(data_end..data_end.checked_add(4)?)?;
    (masked_crc(data).to_le_bytes() == crc).then_some(data_end + 4)
}

/// Whether `tail` is the start of a record cut short: less than a header, or an intact
/// header whose record runs past the end.
fn cut_short(tail: &[u8]) -> bool {
    let Some(header) = tail.get(..12) else {
        return true;
    };
    let (length, crc) = header.split_at(8);
    if masked_crc(length).to_le_bytes() != crc {
        return false;
    }
    let length = u64::from_le_bytes(length.try_into().expect("8 bytes"));
    usize::try_from(length)
        .ok()
        .and_then(|n| n.checked_add(16))
        .is_none_or(|n| n > tail.len())
}

/// Field numbers and wire types of a protobuf key.
fn key(field: u32, wire_type: u32) -> u64 {
    u64::from(field << 3 | wire_type)
}

/// Appends a protobuf varint.
fn varint(mut value: u64, out: &mut Vec<u8>) {
    while value >= 0x80 {
        out.push((value as u8) | 0x80);
        value >>= 7;
    }
    out.push(value as u8);
}

/// Appends a length-delimited field.
fn bytes_field(field: u32, bytes: &[u8], out: &mut Vec<u8>) {
    varint(key(field, 2), out);
    varint(bytes.len() as u64, out);
    out.extend_from_slice(bytes);
}

/// The `Event` that opens every event file: `file_version: "brain.Event:2"`.
pub fn version_event(wall_time: f64) -> Vec<u8> {
    let mut out = Vec::new();
    varint(key(1, 1), &mut out);
    out.extend_from_slice(&wall_time.to_le_bytes());
    bytes_field(3, b"brain.Event:2", &mut out);
    out
}

/// An `Event` at `step` whose summary holds the scalars `(tag, simple_value)`.
pub fn scalar_event<'a>(
    wall_time: f64,
    step: u64,
    scalars: impl IntoIterator<Item = (&'a str, f32)>,
) -> Vec<u8> {
    let mut summary = Vec::new();
    let mut value = Vec::new();
    for (tag, simple_value) in scalars {
        value.clear();
        bytes_field(1, tag.as_bytes(), &mut value);
        varint(key(2, 5), &mut value);
        value.extend_from_slice(&simple_value.to_le_bytes());
        bytes_field(1, &value, &mut summary);
    }
    let mut out = Vec::new();
    varint(key(1, 1), &mut out);
    out.extend_from_slice(&wall_time.to_le_bytes());
    varint(key(2, 0), &mut out);
    varint(step, &mut out);
    bytes_field(5, &summary, &mut out);
    out
}

/// The step of an encoded `Event` that holds a summary; `None` for the version event and
/// for bytes that are not an event.
pub fn summary_step(event: &[u8]) -> Option<u64> {
    let mut at = 0;
    let mut step = 0;
    let mut has_summary = false;
    while at < event.len() {
        let key = read_varint(event, &mut at)?;
        match key & 7 {
            0 => {
                let value = read_varint(event, &mut at)?;
                if key >> 3 == 2 {
                    step = value;
                }
            }
            1 => at = at.checked_add(8).filter(|&end| end <= event.len())?,
            5 => at = at.checked_add(4).filter(|&end| end <= event.len())?,
            2 => {
                let length = usize::try_from(read_varint(event, &mut at)?).ok()?;
                at = at.checked_add(length).filter(|&end| end <= event.len())?;
                has_summary |= key >> 3 == 5;
            }
            _ => return None,
        }
    }
    has_summary.then_some(step)
}

/// Reads a varint at `*at`, advancing past it.
fn read_varint(bytes: &[u8], at: &mut usize) -> Option<u64> {
    let mut value = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *bytes.get(*at)?;
        *at += 1;
        value |= u64::from(byte & 0x7f) << shift;
        if byte < 0x80 {
            return Some(value);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_of_the_standard_check_string() {
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
        // TFRecord's mask of it, as TensorBoard's `masked_crc32c` computes it.
        assert_eq!(masked_crc(b"123456789"), 0xC78A_B0E5);
    }

    #[test]
    fn the_version_event_matches_tensorflows_bytes() {
        // What `tf.summary` writes first, with wall time 0: the key of the double, 8 zero
        // bytes, then field 3 with "brain.Event:2".
        let mut expected = vec![0x09, 0, 0, 0, 0, 0, 0, 0, 0, 0x1a, 13];
        expected.extend_from_slice(b"brain.Event:2");
        assert_eq!(version_event(0.0), expected);
        let mut framed = Vec::new();
        frame(&expected, &mut framed);
        assert_eq!(&framed[..8], &(expected.len() as u64).to_le_bytes());
        assert_eq!(framed.len(), 8 + 4 + expected.len() + 4);
    }

    #[test]
    fn a_scalar_event_in_protobuf_bytes() {
        let event = scalar_event(1.0, 300, [("a", 1.0f32)]);
        let mut expected = vec![0x09];
        expected.extend_from_slice(&1.0f64.to_le_bytes());
        expected.extend_from_slice(&[0x10, 0xac, 0x02]); // step 300 as a varint
        expected.extend_from_slice(&[0x2a, 10, 0x0a, 8, 0x0a, 1, b'a', 0x15]);
        expected.extend_from_slice(&1.0f32.to_le_bytes());
        assert_eq!(event, expected);
        assert_eq!(summary_step(&event), Some(300));
        assert_eq!(summary_step(&version_event(2.0)), None);
    }

    #[test]
    fn a_record_cut_short_at_the_end_is_torn() {
        let mut bytes = Vec::new();
        for step in [1, 2, 3] {
            frame(&scalar_event(0.5, step, [("x", step as f32)]), &mut bytes);
        }
        let whole = records(&bytes);
        assert_eq!(whole.len(), 3);
        assert_eq!(whole[2].0.end, bytes.len());
        let steps = |b: &[u8]| -> Vec<u64> {
            records(b)
                .into_iter()
                .filter_map(|(_, e)| summary_step(e))
                .collect()
        };
        for cut in whole[2].0.start + 1..bytes.len() {
            assert_eq!(steps(&bytes[..cut]), [1, 2], "cut at {cut}");
        }
        for cut in whole[2].0.start + 1..bytes.len() {
            let found = scan(&bytes[..cut]);
            assert_eq!(found.torn, Some(whole[2].0.start..cut), "cut at {cut}");
            assert!(found.damaged.is_empty(), "cut at {cut}");
        }
    }

    #[test]
    fn a_damaged_record_loses_nothing_around_it() {
        let mut bytes = Vec::new();
        for step in 1..=5 {
            frame(&scalar_event(0.5, step, [("x", step as f32)]), &mut bytes);
        }
        let whole = records(&bytes);
        let steps = |b: &[u8]| -> Vec<u64> {
            records(b)
                .into_iter()
                .filter_map(|(_, e)| summary_step(e))
                .collect()
        };
        // Every byte of the third record, header and data alike.
        for at in whole[2].0.clone() {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0x10;
            let found = scan(&flipped);
            assert_eq!(steps(&flipped), [1, 2, 4, 5], "byte {at}");
            assert_eq!(found.damaged, [whole[2].0.clone()], "byte {at}");
            assert_eq!(found.torn, None);
        }
        // The last record damaged, not cut short.
        let mut flipped = bytes.clone();
        let last = whole[4].0.clone();
        flipped[last.end - 1] ^= 1;
        let found = scan(&flipped);
        assert_eq!((found.damaged, found.torn), (vec![last], None));
    }
}
