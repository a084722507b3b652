//! The servo bus: the [`Bus`] trait (instructions to servos by ID), and [`DxlBus`], its
//! implementation on a serial port with the `dynamixel2` crate.

use std::path::Path;
use std::time::{Duration, Instant};

use dynamixel2::instructions::{instruction_id, packet_id, SyncWriteData};
use dynamixel2::{ReadError, WriteError};
use serial2::SerialPort;

use crate::HandError;

/// A servo's answer to a ping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PingInfo {
    pub id: u8,
    pub model_number: u16,
    pub firmware: u8,
    /// The alert bit: the servo has a hardware error (read address 70).
    pub alert: bool,
}

/// Data read from one servo.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    pub id: u8,
    /// The alert bit: the servo has a hardware error (read address 70).
    pub alert: bool,
    pub data: Vec<u8>,
}

/// Dynamixel Protocol 2.0 instructions addressed to servos by ID. Implemented by [`DxlBus`] on
/// a serial port; a test double or a simulator can implement it too.
pub trait Bus {
    fn ping(&mut self, id: u8) -> Result<PingInfo, HandError>;
    /// Reads `len` bytes from `address` of one servo.
    fn read(&mut self, id: u8, address: u16, len: u16) -> Result<Reply, HandError>;
    /// Writes `data` at `address` of one servo; returns the alert bit of its reply.
    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<bool, HandError>;
    /// Reads `len` bytes from `address` of every servo in `ids` in one transaction, replies
    /// in the order of `ids`. Fails if any servo does not answer.
    fn sync_read(&mut self, ids: &[u8], address: u16, len: u16) -> Result<Vec<Reply>, HandError>;
    /// Writes `len` bytes at `address` of several servos in one transaction (no reply).
    fn sync_write(&mut self, address: u16, data: &[(u8, Vec<u8>)]) -> Result<(), HandError>;
}

/// Timeouts and retries of a [`DxlBus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusConfig {
    /// How long to wait for one status packet.
    pub timeout: Duration,
    /// How many times to repeat a request whose reply was lost or corrupt. Only requests that
    /// are safe to repeat are repeated: ping, read, sync read, and writes (every write here
    /// sets an absolute value, so doing it twice is the same as once). Sync write has no reply,
    /// so its loss cannot be seen; it is never repeated.
    pub retries: u32,
}

impl BusConfig {
    pub const DEFAULT: BusConfig = BusConfig {
        timeout: Duration::from_millis(50),
        retries: 2,
    };
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig::DEFAULT
    }
}

/// A Protocol 2.0 bus on a serial port (a U2D2 or an OpenCM's USB serial), through
/// `dynamixel2`.
///
/// Ping, read and write use `dynamixel2`'s packet writer and reader with this bus's own
/// timeout. Sync read is written on those raw calls too, rather than with
/// `dynamixel2::Bus::sync_read`, because that function (0.9.1) drops per-servo errors, returning
/// `Ok` with fewer replies, and pairs the k-th reply read with the k-th ID, so that one lost
/// reply also fails the next servo; here replies are matched to servos by their ID.
pub struct DxlBus {
    bus: dynamixel2::Bus<Vec<u8>, Vec<u8>>,
    config: BusConfig,
}

impl std::fmt::Debug for DxlBus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DxlBus")
            .field("baud_rate", &self.bus.baud_rate())
            .field("config", &self.config)
            .finish()
    }
}

fn write_err(e: WriteError) -> HandError {
    match e {
        WriteError::DiscardBuffer(e) | WriteError::Write(e) => HandError::Io(e),
        WriteError::BufferTooSmall(e) => HandError::Invalid(e.to_string()),
    }
}

fn read_err(id: u8, timeout: Duration, e: ReadError) -> HandError {
    use dynamixel2::InvalidMessage;
    match e {
        ReadError::Io(e) if e.kind() == std::io::ErrorKind::TimedOut => HandError::Timeout {
            id,
            timeout_ms: timeout.as_millis() as u64,
        },
        ReadError::Io(e) => HandError::Io(e),
        ReadError::InvalidMessage(InvalidMessage::InvalidChecksum(c)) => HandError::Crc {
            id,
            received: c.message,
            computed: c.computed,
        },
        ReadError::InvalidMessage(m) => HandError::Protocol {
            id,
            message: m.to_string(),
        },
        ReadError::MotorError(m) => HandError::Instruction {
            id,
            code: m.error_number(),
        },
        ReadError::BufferFull(b) => HandError::Protocol {
            id,
            message: b.to_string(),
        },
    }
}

impl DxlBus {
    /// Opens a serial port (e.g. `/dev/ttyUSB0`) at `baud` (57600 is the servos' default).
    pub fn open(path: impl AsRef<Path>, baud: u32, config: BusConfig) -> Result<Self, HandError> {
        let path = path.as_ref();
        let bus = dynamixel2::Bus::open(path, baud).map_err(|source| HandError::Open {
            path: path.display().to_string(),
            source,
        })?;
        Ok(DxlBus { bus, config })
    }

    /// A bus on a serial port that is already open and configured (raw mode, 8N1).
    pub fn from_port(port: SerialPort, config: BusConfig) -> Result<Self, HandError> {
        let bus = dynamixel2::Bus::with_buffers(port, vec![0; 256], vec![0; 256])
            .map_err(|e| HandError::Io(std::io::Error::other(e.to_string())))?;
        Ok(DxlBus { bus, config })
    }

    pub fn config(&self) -> BusConfig {
        self.config
    }

    fn retry<T>(
        &mut self,
        mut f: impl FnMut(&mut Self) -> Result<T, HandError>,
    ) -> Result<T, HandError> {
        let mut attempt = 0;
        loop {
            match f(self) {
                Err(e) if e.is_transient() && attempt < self.config.retries => attempt += 1,
                r => return r,
            }
        }
    }

    /// One request to one servo and its status packet: (alert, parameters).
    fn transfer(
        &mut self,
        id: u8,
        instruction: u8,
        params: &[u8],
    ) -> Result<(bool, Vec<u8>), HandError> {
        self.bus
            .write_instruction(id, instruction, params.len(), |buf| {
                buf.copy_from_slice(params)
            })
            .map_err(write_err)?;
        let timeout = self.config.timeout;
        let status = self
            .bus
            .read_status_response_deadline(Instant::now() + timeout)
            .map_err(|e| read_err(id, timeout, e))?;
        if status.packet_id() != id {
            return Err(HandError::Protocol {
                id,
                message: format!("reply from servo {} instead", status.packet_id()),
            });
        }
        Ok((status.alert(), status.parameters().to_vec()))
    }

    fn sync_read_once(
        &mut self,
        ids: &[u8],
        address: u16,
        len: u16,
    ) -> Result<Vec<Reply>, HandError> {
        let mut params = Vec::with_capacity(4 + ids.len());
        params.extend_from_slice(&address.to_le_bytes());
        params.extend_from_slice(&len.to_le_bytes());
        params.extend_from_slice(ids);
        self.bus
            .write_instruction(
                packet_id::BROADCAST,
                instruction_id::SYNC_READ,
                params.len(),
                |buf| buf.copy_from_slice(&params),
            )
            .map_err(write_err)?;
        let timeout = self.config.timeout;
        let deadline = Instant::now() + timeout * ids.len() as u32;
        let mut replies: Vec<Option<Reply>> = vec![None; ids.len()];
        let mut first_error = None;
        while replies.iter().any(Option::is_none) {
            let missing = ids[replies.iter().position(Option::is_none).unwrap()];
            match self.bus.read_status_response_deadline(deadline) {
                Ok(status) => {
                    let id = status.packet_id();
                    let Some(k) = ids.iter().position(|&i| i == id) else {
                        continue; // a reply from a servo we did not ask: ignore
                    };
                    let Some(data) = restuffed(status.parameters(), len as usize) else {
                        first_error.get_or_insert(HandError::Protocol {
                            id,
                            message: format!(
                                "{} bytes of data instead of {len}",
                                status.parameters().len()
                            ),
                        });
                        continue;
                    };
                    replies[k] = Some(Reply {
                        id,
                        alert: status.alert(),
                        data,
                    });
                }
                Err(ReadError::Io(e)) if e.kind() == std::io::ErrorKind::TimedOut => {
                    return Err(first_error.unwrap_or(HandError::Timeout {
                        id: missing,
                        timeout_ms: timeout.as_millis() as u64,
                    }));
                }
                Err(ReadError::MotorError(m)) => {
                    // The servo is not known from here (the packet is gone): blame the first
                    // one still missing, which is the one that answers next in ID order.
                    return Err(HandError::Instruction {
                        id: missing,
                        code: m.error_number(),
                    });
                }
                Err(e) => {
                    // A corrupt reply: keep reading the others, then report it.
                    first_error.get_or_insert(read_err(missing, timeout, e));
                }
            }
        }
        Ok(replies.into_iter().map(Option::unwrap).collect())
    }
}

/// A status packet's parameters of the length asked for. `dynamixel2` 0.9.1 undoes the byte
/// stuffing (an `FD` after every `FF FF FD` of the data) with a matcher that starts over on a
/// third `FF`, so that data such as `FF FF FF FD` (a present current of -1 beside a velocity of
/// -1: sensor noise at rest) keeps its stuffing byte and comes one byte too long; the servo
/// sent it right, and sends it again so on a retry while the values stay. Here such
/// parameters are unstuffed again ([`crate::packet::unstuff`], from the e-manual) when that
/// gives the length asked for; anything else is `None`, a malformed reply.
fn restuffed(params: &[u8], len: usize) -> Option<Vec<u8>> {
    if params.len() == len {
        return Some(params.to_vec());
    }
    let fixed = crate::packet::unstuff(params);
    (fixed.len() == len).then_some(fixed)
}

impl Bus for DxlBus {
    fn ping(&mut self, id: u8) -> Result<PingInfo, HandError> {
        self.retry(|b| {
            let (alert, p) = b.transfer(id, instruction_id::PING, &[])?;
            if p.len() != 3 {
                return Err(HandError::Protocol {
                    id,
                    message: format!("ping reply has {} parameters instead of 3", p.len()),
                });
            }
            Ok(PingInfo {
                id,
                model_number: u16::from_le_bytes([p[0], p[1]]),
                firmware: p[2],
                alert,
            })
        })
    }

    fn read(&mut self, id: u8, address: u16, len: u16) -> Result<Reply, HandError> {
        let mut params = address.to_le_bytes().to_vec();
        params.extend_from_slice(&len.to_le_bytes());
        self.retry(|b| {
            let (alert, data) = b.transfer(id, instruction_id::READ, &params)?;
            if data.len() != len as usize {
                return Err(HandError::Protocol {
                    id,
                    message: format!("{} bytes of data instead of {len}", data.len()),
                });
            }
            Ok(Reply { id, alert, data })
        })
    }

    fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<bool, HandError> {
        let mut params = address.to_le_bytes().to_vec();
        params.extend_from_slice(data);
        self.retry(|b| Ok(b.transfer(id, instruction_id::WRITE, &params)?.0))
    }

    fn sync_read(&mut self, ids: &[u8], address: u16, len: u16) -> Result<Vec<Reply>, HandError> {
        if ids.is_empty() {
            return Ok(Vec::new());
        }
        self.retry(|b| b.sync_read_once(ids, address, len))
    }

    fn sync_write(&mut self, address: u16, data: &[(u8, Vec<u8>)]) -> Result<(), HandError> {
        let Some((_, first)) = data.first() else {
            return Ok(());
        };
        let len = first.len();
        if data.iter().any(|(_, d)| d.len() != len) {
            return Err(HandError::Invalid(
                "sync write needs the same number of bytes for every servo".into(),
            ));
        }
        let items: Vec<SyncWriteData<&[u8]>> = data
            .iter()
            .map(|(id, d)| SyncWriteData {
                motor_id: *id,
                data: d.as_slice(),
            })
            .collect();
        self.bus
            .sync_write(address, len as u16, &items)
            .map_err(write_err)
    }
}
