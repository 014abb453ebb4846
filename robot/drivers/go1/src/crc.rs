//! The SDK's `crc32_core` and the command-frame transform (see the crate docs for sources).

/// CRC-32 polynomial of `crc32_core` (the MPEG-2 / Ethernet polynomial, not reflected).
pub const POLY: u32 = 0x04C1_1DB7;
/// Initial value of `crc32_core`.
pub const INIT: u32 = 0xFFFF_FFFF;
/// XOR the v3.8 library applies to the command CRC before the byte rotation.
pub const CMD_XOR: u32 = 0xEDCA_B9DE;

/// Byte-wise table for the MSB-first CRC (a byte table is the same CRC as the SDK's bit loop:
/// per word, its bytes are fed most significant first).
const TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut v = (i as u32) << 24;
        let mut bit = 0;
        while bit < 8 {
            v = if v & 0x8000_0000 != 0 {
                (v << 1) ^ POLY
            } else {
                v << 1
            };
            bit += 1;
        }
        table[i] = v;
        i += 1;
    }
    table
};

/// `crc32_core` over the whole little-endian 32-bit words of `bytes` (a trailing partial
/// word is not covered, as in the SDK, which is called with `len / 4` words): initial value
/// 0xFFFFFFFF, each word MSB first, no reflection, no final XOR.
pub fn crc32_core(bytes: &[u8]) -> u32 {
    let mut crc = INIT;
    for word in bytes.chunks_exact(4) {
        // A little-endian word fed MSB first is its bytes in reverse order.
        for &b in word.iter().rev() {
            crc = (crc << 8) ^ TABLE[((crc >> 24) as u8 ^ b) as usize];
        }
    }
    crc
}

/// The value the v3.8 library stores in a LowCmd: `crc32_core` XOR 0xEDCAB9DE, then its
/// little-endian bytes `[b0, b1, b2, b3]` stored as `[b1, b2, b3, b0]` (the capture's swaps
/// (1,2), (0,3), (0,2); free-dog-sdk's `encryptCrc` writes the same order), i.e. a rotation
/// right by 8 bits of the u32.
pub fn command_crc(covered: &[u8]) -> u32 {
    (crc32_core(covered) ^ CMD_XOR).rotate_right(8)
}

/// The value stored in a LowState: plain `crc32_core` \[capture\].
pub fn state_crc(covered: &[u8]) -> u32 {
    crc32_core(covered)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CRC-32/MPEG-2 over a byte string, bit by bit: the catalogued algorithm with the same
    /// polynomial, init and (absent) reflection/xor-out as `crc32_core`.
    fn mpeg2_bitwise(data: &[u8]) -> u32 {
        let mut crc = INIT;
        for &b in data {
            crc ^= u32::from(b) << 24;
            for _ in 0..8 {
                crc = if crc & 0x8000_0000 != 0 {
                    (crc << 1) ^ POLY
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    /// The SDK's own loop as `comm.h` users copy it: per word, per bit from bit 31, shift,
    /// XOR the polynomial on the old top bit, XOR it again on the data bit.
    fn sdk_bit_loop(words: &[u32]) -> u32 {
        let mut crc = INIT;
        for &data in words {
            let mut xbit = 1u32 << 31;
            for _ in 0..32 {
                if crc & 0x8000_0000 != 0 {
                    crc = (crc << 1) ^ POLY;
                } else {
                    crc <<= 1;
                }
                if data & xbit != 0 {
                    crc ^= POLY;
                }
                xbit >>= 1;
            }
        }
        crc
    }

    #[test]
    fn mpeg2_reference_matches_its_catalogue_check_value() {
        // CRC-32/MPEG-2 check value over "123456789" (CRC catalogue).
        assert_eq!(mpeg2_bitwise(b"123456789"), 0x0376_E6E7);
    }

    #[test]
    fn crc32_core_is_mpeg2_over_big_endian_words() {
        // "12345678" as two little-endian words is the byte string "43218765" in memory.
        assert_eq!(crc32_core(b"43218765"), mpeg2_bitwise(b"12345678"));
        let bytes: Vec<u8> = (0..608u32).map(|i| (i * 37 + 11) as u8).collect();
        let words: Vec<u32> = bytes
            .chunks_exact(4)
            .map(|w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
            .collect();
        assert_eq!(crc32_core(&bytes), sdk_bit_loop(&words));
    }

    #[test]
    fn trailing_partial_word_is_not_covered() {
        assert_eq!(crc32_core(b"abcdefg"), crc32_core(b"abcd"));
        assert_eq!(crc32_core(b""), INIT);
    }

    #[test]
    fn command_transform_is_xor_then_byte_rotation() {
        let covered = [0x5Au8; 608];
        let x = (crc32_core(&covered) ^ CMD_XOR).to_le_bytes();
        let stored = command_crc(&covered).to_le_bytes();
        assert_eq!(stored, [x[1], x[2], x[3], x[0]]);
    }
}
