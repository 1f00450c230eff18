//! Bus messages as bytes on the link, and back.
//!
//! A message crosses as its own `#[repr(C)]` bytes ([`bytemuck::Pod`]: no padding, every bit
//! pattern valid), so encoding is a copy and decoding cannot fail on content, only on length.
//! What the bytes say is checked by the receiver with the bus's own validation, exactly as for
//! a sample from shared memory.

use bus::Limits;
use bus::topics::SliceTopic;
use bus::{Rejection, Validate};
use bytemuck::Pod;

/// The bytes of one message.
pub fn bytes_of<T: Pod>(value: &T) -> &[u8] {
    bytemuck::bytes_of(value)
}

/// A message of type `T` read from exactly `bytes`.
pub fn read<T: Pod>(bytes: &[u8]) -> Result<T, Rejection> {
    bytemuck::try_pod_read_unaligned(bytes).map_err(|_| Rejection::OutOfRange {
        field: "link.length",
    })
}

/// Messages of type `T` packed back to back (a batch of reports).
pub fn read_many<T: Pod>(bytes: &[u8]) -> Result<Vec<T>, Rejection> {
    let size = std::mem::size_of::<T>();
    if size == 0 || !bytes.len().is_multiple_of(size) {
        return Err(Rejection::OutOfRange {
            field: "link.length",
        });
    }
    bytes.chunks_exact(size).map(read::<T>).collect()
}

/// A slice sample as it crosses: header first, then the entries.
pub fn encode_slice<H: Pod, E: Pod>(header: &H, entries: impl IntoIterator<Item = E>) -> Vec<u8> {
    let mut out = bytes_of(header).to_vec();
    for e in entries {
        out.extend_from_slice(bytes_of(&e));
    }
    out
}

/// A slice sample read back: the header and the entries, both unchecked yet.
pub fn decode_slice<H: Pod, E: Pod>(bytes: &[u8]) -> Result<(H, Vec<E>), Rejection> {
    let split = std::mem::size_of::<H>();
    if bytes.len() < split {
        return Err(Rejection::OutOfRange {
            field: "link.length",
        });
    }
    let (head, rest) = bytes.split_at(split);
    Ok((read::<H>(head)?, read_many::<E>(rest)?))
}

/// A whole slice sample of topic `T` read back and checked as a subscriber on the bus checks
/// it: header, length against the header, every entry (one bad entry rejects the sample).
pub fn decode_checked<T: SliceTopic>(
    bytes: &[u8],
    limits: &Limits,
) -> Result<(T::Header, Vec<T::Entry>), Rejection>
where
    T::Header: Pod,
    T::Entry: Pod,
{
    let (header, entries) = decode_slice::<T::Header, T::Entry>(bytes)?;
    header.validate(limits)?;
    T::check_len(&header, entries.len(), limits)?;
    entries.iter().try_for_each(|e| e.validate(limits))?;
    Ok((header, entries))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use bus::topics::AssignmentTopic;
    use bus::{AssignmentHeader, Meta, RobotOrder, RobotReport, SCHEMA_VERSION};

    fn report(sender: u32) -> RobotReport {
        RobotReport {
            meta: Meta {
                schema: SCHEMA_VERSION,
                sender,
                seq: 3,
                sent_ns: 99,
            },
            kind: bus::ReportKind::TICK,
            tick: 7,
            ..Default::default()
        }
    }

    #[test]
    fn messages_round_trip_as_bytes() {
        let batch: Vec<u8> = [report(1), report(2)]
            .iter()
            .flat_map(|r| bytes_of(r).to_vec())
            .collect();
        let back = read_many::<RobotReport>(&batch).unwrap();
        assert_eq!(back, vec![report(1), report(2)]);
        assert!(read_many::<RobotReport>(&batch[1..]).is_err());
        assert!(read::<RobotReport>(&batch).is_err());
    }

    #[test]
    fn slices_are_checked_like_bus_samples() {
        let limits = Limits { robots: 3 };
        let header = AssignmentHeader {
            meta: Meta {
                schema: SCHEMA_VERSION,
                ..Default::default()
            },
            epoch: 1,
            ..Default::default()
        };
        let good = encode_slice(&header, vec![RobotOrder::default(); 3]);
        let (h, orders) = decode_checked::<AssignmentTopic>(&good, &limits).unwrap();
        assert_eq!((h.epoch, orders.len()), (1, 3));
        // Wrong length for the run, a bad entry, a cut sample: all rejected.
        let short = encode_slice(&header, vec![RobotOrder::default(); 2]);
        assert!(decode_checked::<AssignmentTopic>(&short, &limits).is_err());
        let bad = encode_slice(&header, vec![RobotOrder { goal: 10_000 }; 3]);
        assert!(decode_checked::<AssignmentTopic>(&bad, &limits).is_err());
        assert!(decode_checked::<AssignmentTopic>(&good[..good.len() - 1], &limits).is_err());
    }
}
