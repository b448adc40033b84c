//! Readings as BLOBs: f32 values, little-endian, four bytes each.

use super::StoreError;

/// Bytes of one stored reading.
const BYTES_PER_READING: usize = 4;

/// Encodes `readings` as a BLOB, bit for bit.
pub(crate) fn encode_readings(readings: &[f32]) -> Vec<u8> {
    readings
        .iter()
        .flat_map(|value| value.to_le_bytes())
        .collect()
}

/// Decodes a BLOB of `column` into readings, bit for bit.
pub(crate) fn decode_readings(column: &'static str, blob: &[u8]) -> Result<Vec<f32>, StoreError> {
    if blob.len() % BYTES_PER_READING != 0 {
        return Err(StoreError::BadReadings {
            column,
            len: blob.len(),
        });
    }
    Ok(blob
        .chunks_exact(BYTES_PER_READING)
        .map(|bytes| f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn readings_are_little_endian_four_bytes_each() {
        assert_eq!(
            encode_readings(&[1.0, -2.5]),
            vec![0, 0, 0x80, 0x3f, 0, 0, 0x20, 0xc0]
        );
    }

    #[test]
    fn odd_special_values_decode_to_the_same_bits() {
        let readings = [
            f32::NAN,
            -0.0,
            f32::INFINITY,
            f32::MIN_POSITIVE / 2.0,
            f32::MAX,
        ];
        let decoded = decode_readings("prototype", &encode_readings(&readings)).unwrap();
        let bits = |values: &[f32]| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&decoded), bits(&readings));
    }

    #[test]
    fn rejects_a_blob_that_is_not_whole_readings() {
        let error = decode_readings("mean", &[0, 0, 0]).unwrap_err();
        assert!(matches!(
            error,
            StoreError::BadReadings {
                column: "mean",
                len: 3
            }
        ));
    }
}
