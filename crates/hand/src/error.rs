use std::io;

use crate::servo::{instruction_error_name, HardwareErrors};

/// What can go wrong talking to the hand.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("cannot open serial port `{path}`: {source}")]
    Open {
        path: String,
        #[source]
        source: io::Error,
    },
    #[error("serial port I/O: {0}")]
    Io(#[source] io::Error),
    #[error("servo {id}: no reply within {timeout_ms} ms (is it powered, wired, and set to this ID and baud rate?)")]
    Timeout { id: u8, timeout_ms: u64 },
    #[error("servo {id}: corrupt reply (CRC {received:#06x}, computed {computed:#06x}): check cabling, termination and baud rate")]
    Crc {
        id: u8,
        received: u16,
        computed: u16,
    },
    #[error("servo {id}: malformed reply: {message}")]
    Protocol { id: u8, message: String },
    #[error("servo {id} rejected the instruction: {} ({code:#04x})", instruction_error_name(*code))]
    Instruction { id: u8, code: u8 },
    #[error("servos {ids:?} do not answer a ping; found on the bus: {found:?}")]
    Missing { ids: Vec<u8>, found: Vec<u8> },
    #[error("servo {id} is a model {model_number}, not a {expected} (model {expected_number})")]
    WrongModel {
        id: u8,
        model_number: u16,
        expected: &'static str,
        expected_number: u16,
    },
    #[error("servo {id} reports a hardware error: {errors}; it shut itself down and needs a reboot (power cycle or the Reboot instruction)")]
    Hardware { id: u8, errors: HardwareErrors },
    #[error("invalid request: {0}")]
    Invalid(String),
    /// A fault that ended a session: the hand was stopped (torque off) before this was returned.
    #[error("{cause}; the hand was stopped{}", match .torque_off { Some(e) => format!(", but switching the torque off failed too: {e}"), None => " (torque off)".to_string() })]
    Stopped {
        cause: Box<HandError>,
        torque_off: Option<Box<HandError>>,
    },
}

impl HandError {
    /// Whether repeating the same request may succeed (a lost or corrupt reply).
    pub fn is_transient(&self) -> bool {
        matches!(
            self,
            HandError::Timeout { .. } | HandError::Crc { .. } | HandError::Protocol { .. }
        )
    }

    /// The error behind a [`HandError::Stopped`], or this one.
    pub fn cause(&self) -> &HandError {
        match self {
            HandError::Stopped { cause, .. } => cause.cause(),
            e => e,
        }
    }
}
