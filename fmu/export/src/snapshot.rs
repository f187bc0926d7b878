//! FMU states: what fmi2GetFMUstate saves, and its serialized form.
//!
//! Layout (all integers little-endian):
//! `magic "PNDBFMU\0"` (8) · format version u32 · model state version u32 ·
//! GUID length u16 · GUID bytes · payload length u32 · payload (postcard) ·
//! FNV-1a 64 of everything before it. A blob is refused unless every part checks:
//! magic, versions, the GUID of this FMU, the exact length and the checksum.

use serde::{Deserialize, Serialize};

use crate::state::FmuState;
use crate::time::Clock;
use crate::values::Values;

/// The magic bytes that start a serialized FMU state.
pub const MAGIC: [u8; 8] = *b"PNDBFMU\0";
/// The version of the layout above and of [`Snapshot`]'s fields: 2 since the
/// snapshot carries the instance's [`Clock`] (version 1 had only the start time;
/// its blobs are refused).
pub const FORMAT_VERSION: u32 = 2;

/// Everything an instance is, at one moment, apart from its logger.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot<S> {
    /// The state machine's state.
    pub state: FmuState,
    /// The instance's time: fmi2SetupExperiment's start time, the samples done,
    /// the time reached.
    pub clock: Clock,
    /// Whether the model had been built from the parameters.
    pub built: bool,
    /// The variable values.
    pub values: Values,
    /// The model's dynamic state.
    pub model: S,
}

fn fnv1a_64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x100000001b3)
    })
}

/// The serialized form of `snapshot` for the FMU with `guid`.
pub fn encode<S: Serialize>(snapshot: &Snapshot<S>, guid: &str, state_version: u32) -> Vec<u8> {
    let payload = postcard::to_stdvec(snapshot).expect("a snapshot always serializes");
    let mut out = Vec::with_capacity(payload.len() + guid.len() + 40);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&state_version.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u16).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&payload);
    let sum = fnv1a_64(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err(format!("the serialized FMU state is truncated (in the {what})"));
        }
        let (head, tail) = self.0.split_at(n);
        self.0 = tail;
        Ok(head)
    }
    fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4, what)?.try_into().expect("4 bytes"),
        ))
    }
}

/// Reads a serialized state of the FMU with `guid`; every check of the layout
/// must pass.
pub fn decode<S: for<'de> Deserialize<'de>>(
    bytes: &[u8],
    guid: &str,
    state_version: u32,
) -> Result<Snapshot<S>, String> {
    let mut c = Cursor(bytes);
    if c.take(8, "magic")? != MAGIC {
        return Err("not a serialized FMU state of this project (bad magic bytes)".into());
    }
    let format = c.u32("format version")?;
    if format != FORMAT_VERSION {
        return Err(format!(
            "serialized FMU state has format version {format}, this FMU reads {FORMAT_VERSION}"
        ));
    }
    let version = c.u32("state version")?;
    let guid_len = u16::from_le_bytes(c.take(2, "GUID length")?.try_into().expect("2 bytes")) as usize;
    let their_guid = c.take(guid_len, "GUID")?;
    // Another FMU's state is named as such, whatever its model's state version.
    if their_guid != guid.as_bytes() {
        return Err(format!(
            "serialized FMU state belongs to another FMU (GUID {}, this FMU is {guid})",
            String::from_utf8_lossy(their_guid)
        ));
    }
    if version != state_version {
        return Err(format!(
            "serialized FMU state has model state version {version}, this FMU reads {state_version}"
        ));
    }
    let len = c.u32("payload length")? as usize;
    let payload = c.take(len, "payload")?;
    let body_len = bytes.len() - c.0.len();
    let sum = u64::from_le_bytes(c.take(8, "checksum")?.try_into().expect("8 bytes"));
    if !c.0.is_empty() {
        return Err(format!("serialized FMU state has {} bytes too many", c.0.len()));
    }
    if sum != fnv1a_64(&bytes[..body_len]) {
        return Err("serialized FMU state is corrupt (checksum mismatch)".into());
    }
    postcard::from_bytes(payload).map_err(|e| format!("serialized FMU state cannot be decoded: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot<(u64, f64)> {
        Snapshot {
            state: FmuState::StepComplete,
            clock: Clock {
                start: 0.5,
                samples: 12,
                time: 0.512,
            },
            built: true,
            values: Values {
                real: vec![1.5, -2.0],
                integer: vec![3],
                boolean: vec![true],
            },
            model: (7, 0.25),
        }
    }

    #[test]
    fn round_trip_and_every_corruption_is_refused() {
        let blob = encode(&sample(), "{guid}", 1);
        assert_eq!(decode::<(u64, f64)>(&blob, "{guid}", 1).unwrap(), sample());
        for cut in 0..blob.len() {
            assert!(
                decode::<(u64, f64)>(&blob[..cut], "{guid}", 1).is_err(),
                "cut at {cut}"
            );
        }
        for i in 0..blob.len() {
            let mut bad = blob.clone();
            bad[i] ^= 0x40;
            assert!(decode::<(u64, f64)>(&bad, "{guid}", 1).is_err(), "flip at {i}");
        }
        assert!(decode::<(u64, f64)>(&blob, "{other}", 1).is_err());
        assert!(decode::<(u64, f64)>(&blob, "{guid}", 2).is_err());
        // Another FMU's blob is named as such even if its model state version
        // differs too.
        let err = decode::<(u64, f64)>(&blob, "{other}", 2).unwrap_err();
        assert!(err.contains("belongs to another FMU"), "{err}");
        let mut long = blob.clone();
        long.push(0);
        assert!(decode::<(u64, f64)>(&long, "{guid}", 1).is_err());
    }

    #[test]
    fn a_blob_of_another_format_version_is_refused_even_if_well_formed() {
        let blob = encode(&sample(), "{guid}", 1);
        for version in [1u32, FORMAT_VERSION + 1] {
            let mut old = blob[..blob.len() - 8].to_vec();
            old[8..12].copy_from_slice(&version.to_le_bytes());
            let sum = fnv1a_64(&old);
            old.extend_from_slice(&sum.to_le_bytes());
            let err = decode::<(u64, f64)>(&old, "{guid}", 1).unwrap_err();
            assert!(
                err.contains(&format!(
                    "format version {version}, this FMU reads {FORMAT_VERSION}"
                )),
                "{err}"
            );
        }
    }
}
