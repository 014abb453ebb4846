//! CRC-16 of Dynamixel Protocol 2.0: polynomial 0x8005, initial value 0, not reflected, no final
//! XOR (the "CRC-16/BUYPASS" parameters; ROBOTIS e-manual, "Protocol 2.0", CRC section).
//!
//! It covers every byte of a packet before the CRC field, header included, *after* byte
//! stuffing, and is sent little-endian.

const POLY: u16 = 0x8005;

/// 256-entry table for the MSB-first shift register, built at compile time.
const TABLE: [u16; 256] = build_table();

const fn build_table() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut reg = (byte as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            reg = if reg & 0x8000 != 0 {
                (reg << 1) ^ POLY
            } else {
                reg << 1
            };
            bit += 1;
        }
        table[byte] = reg;
        byte += 1;
    }
    table
}

/// Continues a CRC over `bytes` from `crc` (start from 0).
pub fn update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let index = ((crc >> 8) as u8 ^ b) as usize;
        crc = (crc << 8) ^ TABLE[index];
    }
    crc
}

/// The CRC of `bytes` from the initial value 0.
pub fn crc16(bytes: &[u8]) -> u16 {
    update(0, bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-by-bit reference, independent of the table.
    fn slow(bytes: &[u8]) -> u16 {
        let mut crc: u16 = 0;
        for &b in bytes {
            crc ^= u16::from(b) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ POLY
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    #[test]
    fn check_value_of_the_crc16_buypass_catalogue() {
        // The standard check input "123456789" gives 0xFEE8 for CRC-16/BUYPASS.
        assert_eq!(crc16(b"123456789"), 0xFEE8);
        assert_eq!(slow(b"123456789"), 0xFEE8);
    }

    #[test]
    fn ping_to_id_1_matches_the_e_manual() {
        // e-manual Protocol 2.0 ping example: FF FF FD 00 01 03 00 01 | 19 4E.
        let body = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01];
        assert_eq!(crc16(&body), 0x4E19);
    }

    #[test]
    fn table_agrees_with_bitwise_on_many_inputs() {
        let mut x: u32 = 0x1234_5678;
        let mut buf = [0u8; 64];
        for len in 0..64 {
            for b in buf.iter_mut().take(len) {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                *b = (x >> 24) as u8;
            }
            assert_eq!(crc16(&buf[..len]), slow(&buf[..len]), "len {len}");
            // Continuation equals one pass.
            let (a, b) = buf[..len].split_at(len / 2);
            assert_eq!(update(crc16(a), b), crc16(&buf[..len]));
        }
    }
}
