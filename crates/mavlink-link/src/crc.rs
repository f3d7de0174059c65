//! The MAVLink checksum: CRC-16/MCRF4XX ("X.25" in the MAVLink documentation), seeded with
//! 0xFFFF, over the frame from the byte after the start marker to the end of the payload, then
//! the message's CRC_EXTRA byte.

/// Lookup table of the reflected polynomial 0x8408 (CRC-16/MCRF4XX).
const TABLE: [u16; 256] = make_table();

const fn make_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u16;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x8408
            } else {
                crc >> 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

/// Initial value of the MAVLink checksum.
pub const CRC_INIT: u16 = 0xFFFF;

/// Accumulates `data` into the running checksum `crc`.
#[inline]
pub fn accumulate(mut crc: u16, data: &[u8]) -> u16 {
    for &b in data {
        crc = (crc >> 8) ^ TABLE[((crc ^ b as u16) & 0xFF) as usize];
    }
    crc
}

/// Checksum of a frame body (`data` = bytes after the start marker up to the end of the payload)
/// completed with the message's CRC_EXTRA byte.
#[inline]
pub fn frame_crc(data: &[u8], crc_extra: u8) -> u16 {
    accumulate(accumulate(CRC_INIT, data), &[crc_extra])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bitwise definition of the MAVLink documentation (`crc_accumulate` of the C library).
    fn reference(data: &[u8]) -> u16 {
        let mut crc: u16 = 0xFFFF;
        for &b in data {
            let mut tmp = b ^ (crc & 0xFF) as u8;
            tmp ^= tmp << 4;
            crc = (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4);
        }
        crc
    }

    #[test]
    fn table_matches_bitwise_definition() {
        let data: Vec<u8> = (0..=255u8).chain(0..=255u8).rev().collect();
        for n in [0usize, 1, 2, 7, 100, 511] {
            assert_eq!(accumulate(CRC_INIT, &data[..n]), reference(&data[..n]));
        }
        // CRC-16/MCRF4XX check value of "123456789".
        assert_eq!(accumulate(CRC_INIT, b"123456789"), 0x6F91);
    }
}
