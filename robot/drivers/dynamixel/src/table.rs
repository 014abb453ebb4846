//! The X-series control-table items this crate uses, as listed for the XC330-T288-T in the
//! ROBOTIS e-manual (`docs/en/dxl/x/xc330-t288/`, "Control Table"). Address, size in bytes.

/// Model number (EEPROM, read-only, 2 bytes); the XC330-T288-T reports 1220.
pub const MODEL_NUMBER: u16 = 0;
/// Firmware version (1 byte).
pub const FIRMWARE_VERSION: u16 = 6;
/// ID (EEPROM, 1 byte).
pub const ID: u16 = 7;
/// Baud rate index (EEPROM, 1 byte): 3 = 1 Mbps.
pub const BAUD_RATE: u16 = 8;
/// Return delay time (EEPROM, 1 byte), 2 µs units; the LocoMan set-up uses 0.
pub const RETURN_DELAY_TIME: u16 = 9;
/// Operating mode (EEPROM, 1 byte): 3 position, 4 extended position, 5 current-based position.
pub const OPERATING_MODE: u16 = 11;
/// Current limit (EEPROM, 2 bytes, mA): 910 on the XC330-T288-T.
pub const CURRENT_LIMIT: u16 = 38;
/// Torque enable (RAM, 1 byte). EEPROM items can only be written while it is 0.
pub const TORQUE_ENABLE: u16 = 64;
/// Status return level (RAM, 1 byte): 2 = answer every instruction.
pub const STATUS_RETURN_LEVEL: u16 = 68;
/// Hardware error status (RAM, read-only, 1 byte): see [`HardwareError`].
pub const HARDWARE_ERROR_STATUS: u16 = 70;
/// Velocity I / P gains (RAM, 2 bytes each).
pub const VELOCITY_I_GAIN: u16 = 76;
pub const VELOCITY_P_GAIN: u16 = 78;
/// Position D / I / P gains (RAM, 2 bytes each) of the servo's own position PID.
pub const POSITION_D_GAIN: u16 = 80;
pub const POSITION_I_GAIN: u16 = 82;
pub const POSITION_P_GAIN: u16 = 84;
/// Goal current (RAM, 2 bytes, signed, mA): the current limit in current-based position mode.
pub const GOAL_CURRENT: u16 = 102;
/// Goal position (RAM, 4 bytes, signed, ticks).
pub const GOAL_POSITION: u16 = 116;
/// Present current (RAM, 2 bytes, signed, mA).
pub const PRESENT_CURRENT: u16 = 126;
/// Present velocity (RAM, 4 bytes, signed, 0.229 rev/min).
pub const PRESENT_VELOCITY: u16 = 128;
/// Present position (RAM, 4 bytes, signed, ticks).
pub const PRESENT_POSITION: u16 = 132;
/// Present input voltage (RAM, 2 bytes, 0.1 V).
pub const PRESENT_INPUT_VOLTAGE: u16 = 144;
/// Present temperature (RAM, 1 byte, °C).
pub const PRESENT_TEMPERATURE: u16 = 146;

/// Model number of the XC330-T288-T (e-manual control table, address 0).
pub const XC330_T288_MODEL: u16 = 1220;
/// Operating mode value for current-based position control.
pub const MODE_CURRENT_BASED_POSITION: u8 = 5;
/// Encoder ticks per revolution.
pub const TICKS_PER_REV: f64 = 4096.0;
/// Present-velocity unit, rev/min per count.
pub const VELOCITY_UNIT_RPM: f64 = 0.229;
/// Goal position range in current-based position (multi-turn) mode, ticks.
pub const MULTI_TURN_LIMIT: i32 = 1_048_575;

/// Hardware Error Status (address 70) bits (e-manual, "Hardware Error Status"). While any bit
/// is set the servo sets the alert bit of every status packet; overload and overheating also
/// switch its torque off (Shutdown, address 63, selects which bits do). Only a reboot clears it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HardwareError(pub u8);

impl HardwareError {
    pub const INPUT_VOLTAGE: u8 = 1 << 0;
    pub const OVERHEATING: u8 = 1 << 2;
    pub const MOTOR_ENCODER: u8 = 1 << 3;
    pub const ELECTRICAL_SHOCK: u8 = 1 << 4;
    pub const OVERLOAD: u8 = 1 << 5;

    const MEANINGS: [(u8, &'static str); 5] = [
        (
            Self::INPUT_VOLTAGE,
            "input voltage outside the configured range",
        ),
        (
            Self::OVERHEATING,
            "internal temperature above the temperature limit",
        ),
        (Self::MOTOR_ENCODER, "motor encoder malfunction"),
        (
            Self::ELECTRICAL_SHOCK,
            "electrical shock or insufficient power",
        ),
        (Self::OVERLOAD, "persistent load above the maximum output"),
    ];

    pub fn is_set(self) -> bool {
        self.0 != 0
    }

    /// The meaning of each set bit (unknown bits are reported by their number).
    pub fn meanings(self) -> impl Iterator<Item = &'static str> {
        Self::MEANINGS
            .into_iter()
            .filter(move |(bit, _)| self.0 & bit != 0)
            .map(|(_, m)| m)
    }
}

impl core::fmt::Display for HardwareError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0 == 0 {
            return write!(f, "no hardware error");
        }
        let mut first = true;
        for m in self.meanings() {
            write!(f, "{}{m}", if first { "" } else { "; " })?;
            first = false;
        }
        let known: u8 = Self::MEANINGS.iter().map(|(b, _)| b).fold(0, |a, b| a | b);
        if self.0 & !known != 0 {
            write!(
                f,
                "{}undocumented bits {:#04x}",
                if first { "" } else { "; " },
                self.0 & !known
            )?;
        }
        write!(f, " (status {:#04x})", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hardware_error_meanings() {
        let e = HardwareError(HardwareError::OVERLOAD | HardwareError::INPUT_VOLTAGE);
        let s = e.to_string();
        assert!(
            s.contains("input voltage") && s.contains("persistent load"),
            "{s}"
        );
        assert!(s.contains("0x21"), "{s}");
        assert_eq!(
            HardwareError(0x40).to_string(),
            "undocumented bits 0x40 (status 0x40)"
        );
    }
}
