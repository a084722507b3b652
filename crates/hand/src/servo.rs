//! The servos: control table addresses, models, and the conversion of raw counts to SI units.
//!
//! Addresses are those of the ROBOTIS e-manual for the X series (XM430-W350, XM430-W210) and MX
//! with Protocol 2.0 firmware (MX-64(2.0), MX-106(2.0)), which share the layout used here.

use std::f64::consts::TAU;
use std::fmt;

/// Control table addresses (Protocol 2.0 X / MX(2.0) layout) and their sizes in bytes.
pub mod addr {
    /// Model number (2 bytes, read only).
    pub const MODEL_NUMBER: u16 = 0;
    /// Firmware version (1 byte, read only).
    pub const FIRMWARE_VERSION: u16 = 6;
    /// ID (1 byte, EEPROM).
    pub const ID: u16 = 7;
    /// Operating mode (1 byte, EEPROM): see [`super::OperatingMode`].
    pub const OPERATING_MODE: u16 = 11;
    /// Current limit (2 bytes, EEPROM), in current units.
    pub const CURRENT_LIMIT: u16 = 38;
    /// Max / min position limit (4 bytes each, EEPROM).
    pub const MAX_POSITION_LIMIT: u16 = 48;
    pub const MIN_POSITION_LIMIT: u16 = 52;
    /// Which hardware errors shut the servo down (1 byte, EEPROM).
    pub const SHUTDOWN: u16 = 63;
    /// Torque enable (1 byte): 1 on, 0 off. EEPROM fields can only be written while it is 0.
    pub const TORQUE_ENABLE: u16 = 64;
    /// Status return level (1 byte): 2 (default) answers every instruction.
    pub const STATUS_RETURN_LEVEL: u16 = 68;
    /// Hardware error status (1 byte, read only): see [`super::HardwareErrors`].
    pub const HARDWARE_ERROR_STATUS: u16 = 70;
    /// Goal current (2 bytes, signed).
    pub const GOAL_CURRENT: u16 = 102;
    /// Goal position (4 bytes, signed), in counts.
    pub const GOAL_POSITION: u16 = 116;
    /// Present current (2 bytes, signed), in current units.
    pub const PRESENT_CURRENT: u16 = 126;
    /// Present velocity (4 bytes, signed), 0.229 rev/min per unit.
    pub const PRESENT_VELOCITY: u16 = 128;
    /// Present position (4 bytes, signed), in counts.
    pub const PRESENT_POSITION: u16 = 132;
    /// One past the last byte the control table of these models defines.
    pub const TABLE_SIZE: usize = 662;
}

/// Counts per turn of the 12-bit absolute encoder.
pub const COUNTS_PER_TURN: f64 = 4096.0;
/// The count at angle 0 (the horn's centre).
pub const CENTRE_COUNT: i32 = 2048;

/// Operating modes (address 11).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum OperatingMode {
    Current = 0,
    Velocity = 1,
    Position = 3,
    ExtendedPosition = 4,
    /// Position control with the current (torque) bounded by goal current: what an
    /// underactuated gripper wants, so that it squeezes an object without overloading.
    CurrentBasedPosition = 5,
    Pwm = 16,
}

/// What a servo model's raw units mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoModel {
    pub name: &'static str,
    /// Value of the model number register (address 0).
    pub model_number: u16,
    /// Amperes per unit of present current / current limit.
    pub amps_per_unit: f64,
    /// Output torque per ampere (N·m/A), from the stall point of the data sheet: stall torque
    /// over stall current at 12 V. A linear approximation through the origin: it ignores the
    /// no-load current and friction, so small torques read high by roughly
    /// `k_t * I_no_load`; good enough to tell a firm grasp from a light one, not a force sensor.
    pub newton_metres_per_amp: f64,
    /// Factory current limit (address 38), in units.
    pub default_current_limit: u16,
}

impl ServoModel {
    /// XM430-W350: model 1020, 2.69 mA per unit, stall 4.1 N·m at 2.3 A (12 V): 1.78 N·m/A.
    pub const XM430_W350: ServoModel = ServoModel {
        name: "XM430-W350",
        model_number: 1020,
        amps_per_unit: 2.69e-3,
        newton_metres_per_amp: 4.1 / 2.3,
        default_current_limit: 1193,
    };
    /// XM430-W210: model 1030, 2.69 mA per unit, stall 3.0 N·m at 2.3 A (12 V): 1.30 N·m/A.
    pub const XM430_W210: ServoModel = ServoModel {
        name: "XM430-W210",
        model_number: 1030,
        amps_per_unit: 2.69e-3,
        newton_metres_per_amp: 3.0 / 2.3,
        default_current_limit: 1193,
    };
    /// MX-64(2.0): model 311, 3.36 mA per unit, stall 6.0 N·m at 4.1 A (12 V).
    pub const MX64_2: ServoModel = ServoModel {
        name: "MX-64(2.0)",
        model_number: 311,
        amps_per_unit: 3.36e-3,
        newton_metres_per_amp: 6.0 / 4.1,
        default_current_limit: 1941,
    };
    /// MX-106(2.0): model 321, 3.36 mA per unit, stall 8.4 N·m at 5.2 A (12 V).
    pub const MX106_2: ServoModel = ServoModel {
        name: "MX-106(2.0)",
        model_number: 321,
        amps_per_unit: 3.36e-3,
        newton_metres_per_amp: 8.4 / 5.2,
        default_current_limit: 2047,
    };

    pub const KNOWN: [ServoModel; 4] = [
        ServoModel::XM430_W350,
        ServoModel::XM430_W210,
        ServoModel::MX64_2,
        ServoModel::MX106_2,
    ];

    /// The model with this model number, if known.
    pub fn from_model_number(n: u16) -> Option<ServoModel> {
        Self::KNOWN.into_iter().find(|m| m.model_number == n)
    }

    /// The model of a short name, case-insensitive: `xm430-w350` (or `xm430`), `xm430-w210`,
    /// `mx64` (`mx-64`), `mx106` (`mx-106`).
    pub fn from_name(name: &str) -> Option<ServoModel> {
        Some(match name.to_ascii_lowercase().as_str() {
            "xm430-w350" | "xm430" => ServoModel::XM430_W350,
            "xm430-w210" => ServoModel::XM430_W210,
            "mx64" | "mx-64" => ServoModel::MX64_2,
            "mx106" | "mx-106" => ServoModel::MX106_2,
            _ => return None,
        })
    }

    /// Present current (raw, signed) to amperes.
    pub fn current_amps(&self, raw: i16) -> f64 {
        raw as f64 * self.amps_per_unit
    }

    /// Present current (raw, signed) to output torque in N·m (see `newton_metres_per_amp`).
    pub fn torque_nm(&self, raw: i16) -> f64 {
        self.current_amps(raw) * self.newton_metres_per_amp
    }

    /// A torque in N·m to current units, rounded and clamped to `limit`.
    pub fn torque_to_units(&self, nm: f64, limit: u16) -> i16 {
        let u = (nm / self.newton_metres_per_amp / self.amps_per_unit).round();
        u.clamp(-(limit as f64), limit as f64) as i16
    }
}

/// Position counts to radians, 0 at the centre count 2048.
pub fn counts_to_rad(counts: i32) -> f64 {
    (counts - CENTRE_COUNT) as f64 * TAU / COUNTS_PER_TURN
}

/// Radians to position counts (rounded), 2048 at 0.
pub fn rad_to_counts(rad: f64) -> i32 {
    (rad * COUNTS_PER_TURN / TAU).round() as i32 + CENTRE_COUNT
}

/// Hardware error status bits (address 70), as the X series and MX(2.0) define them.
#[derive(Clone, Copy, PartialEq, Eq, Default)]
pub struct HardwareErrors(pub u8);

impl HardwareErrors {
    pub const INPUT_VOLTAGE: u8 = 1 << 0;
    pub const OVERHEATING: u8 = 1 << 2;
    pub const MOTOR_ENCODER: u8 = 1 << 3;
    pub const ELECTRICAL_SHOCK: u8 = 1 << 4;
    pub const OVERLOAD: u8 = 1 << 5;

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    pub fn overload(self) -> bool {
        self.0 & Self::OVERLOAD != 0
    }
    /// The names of the bits that are set.
    pub fn names(self) -> Vec<&'static str> {
        let mut v = Vec::new();
        for (bit, name) in [
            (Self::INPUT_VOLTAGE, "input voltage"),
            (1 << 1, "motor hall sensor"),
            (Self::OVERHEATING, "overheating"),
            (Self::MOTOR_ENCODER, "motor encoder"),
            (Self::ELECTRICAL_SHOCK, "electrical shock"),
            (Self::OVERLOAD, "overload"),
            (1 << 6, "bit 6"),
            (1 << 7, "bit 7"),
        ] {
            if self.0 & bit != 0 {
                v.push(name);
            }
        }
        v
    }
}

impl fmt::Display for HardwareErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            f.write_str("none")
        } else {
            write!(f, "{} (status {:#04x})", self.names().join(", "), self.0)
        }
    }
}

impl fmt::Debug for HardwareErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "HardwareErrors({self})")
    }
}

/// A status packet's error number (bits 0..6 of its error byte) in words.
pub fn instruction_error_name(code: u8) -> &'static str {
    match code {
        0x01 => "result fail",
        0x02 => "instruction error",
        0x03 => "CRC error (the servo received a corrupt packet)",
        0x04 => "data range error",
        0x05 => "data length error",
        0x06 => "data limit error",
        0x07 => "access error (read-only address, or EEPROM written with torque on)",
        _ => "unknown error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_convert_around_the_centre() {
        assert_eq!(counts_to_rad(2048), 0.0);
        assert!((counts_to_rad(3072) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((counts_to_rad(0) + std::f64::consts::PI).abs() < 1e-12);
        for c in [0, 1, 1000, 2048, 4095] {
            assert_eq!(rad_to_counts(counts_to_rad(c)), c);
        }
    }

    #[test]
    fn currents_convert_to_torque() {
        let m = ServoModel::XM430_W350;
        // 855 units = 2.3 A: the stall current, so the stall torque.
        let raw = (2.3 / 2.69e-3_f64).round() as i16;
        assert!((m.torque_nm(raw) - 4.1).abs() < 0.01);
        assert!((m.current_amps(-100) + 0.269).abs() < 1e-12);
        assert_eq!(m.torque_to_units(100.0, 1193), 1193);
        assert_eq!(m.torque_to_units(m.torque_nm(300), 1193), 300);
        assert_eq!(
            ServoModel::from_model_number(1020),
            Some(ServoModel::XM430_W350)
        );
        assert_eq!(ServoModel::from_model_number(1), None);
        assert_eq!(ServoModel::from_name("XM430"), Some(ServoModel::XM430_W350));
        assert_eq!(ServoModel::from_name("mx-106"), Some(ServoModel::MX106_2));
        assert_eq!(ServoModel::from_name("ax12"), None);
    }

    #[test]
    fn hardware_errors_name_their_bits() {
        let e = HardwareErrors(HardwareErrors::OVERLOAD | HardwareErrors::OVERHEATING);
        assert!(e.overload());
        assert_eq!(e.names(), vec!["overheating", "overload"]);
        assert!(e.to_string().contains("0x24"));
    }
}
