//! Virtual servos: the *device* side of Protocol 2.0, in process, on a pseudo-terminal, so that
//! the real client ([`proprio_hand::DxlBus`], [`proprio_hand::ServoHand`]) is tested end to end over a serial
//! port without hardware.
//!
//! A responder thread reads instruction packets from the pty's master side, checks their CRC
//! ([`proprio_hand::packet`], written from the e-manual independently of `dynamixel2`), keeps a
//! control table per servo (XM430 layout: model, operating mode, current limit, torque enable,
//! hardware error status, goal and present position and current), and answers with status
//! packets: ping (also broadcast), read, write, reg write and action, sync read, fast sync read,
//! bulk read, sync write, bulk write and reboot, each as its status return level (address 68)
//! allows. A servo with torque on moves its present position toward the goal, by at most
//! `speed` counts per instruction received; an optional contact position stops it there and
//! raises its present current with the squeeze, up to the current limit (an object in the hand).
//! [`crate::virtual_hand`] uses the same responder with the physics simulator moving the servos
//! instead.
//!
//! Fault switches ([`VirtualServos`]): corrupt the CRC of the next n replies or of each reply
//! with a probability, drop the next n replies or each with a probability, remove a servo from
//! the bus, set hardware error bits (overload shuts the servo down: torque off, alert bit in
//! every reply, as the real servo does).
//!
//! Two logs, for tests on the wire: every instruction packet received ([`Received`],
//! [`VirtualServos::take_log`]) and every register write a servo was asked to make, by whatever
//! instruction (Write, Action of a Reg Write, Sync Write, Bulk Write), with its outcome
//! ([`RegisterWrite`], [`VirtualServos::take_writes`]): e.g. the last write to torque enable
//! (address 64) of each servo says whether a session left the torque on.

use std::collections::BTreeMap;
use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use serial2::SerialPort;

use proprio_hand::packet::{self, inst, status_error, Parsed, BROADCAST_ID};
use proprio_hand::servo::{addr, HardwareErrors, ServoModel};

/// One virtual servo's control table and motion.
#[derive(Debug, Clone)]
pub struct ServoTable {
    pub memory: Vec<u8>,
    /// Counts moved toward the goal per instruction received while torque is on.
    pub speed: i32,
    /// Where an object stops the finger (counts), if any.
    pub contact: Option<i32>,
    /// Current units per count of squeeze past the contact.
    pub stiffness: f64,
}

impl ServoTable {
    /// A servo of `model` with this ID at the centre position, torque off.
    pub fn new(id: u8, model: ServoModel) -> Self {
        let mut t = ServoTable {
            memory: vec![0; addr::TABLE_SIZE],
            speed: 64,
            contact: None,
            stiffness: 2.0,
        };
        t.set(addr::MODEL_NUMBER, &model.model_number.to_le_bytes());
        t.set(addr::FIRMWARE_VERSION, &[46]);
        t.set(addr::ID, &[id]);
        t.set(addr::OPERATING_MODE, &[3]);
        t.set(
            addr::CURRENT_LIMIT,
            &model.default_current_limit.to_le_bytes(),
        );
        t.set(addr::MAX_POSITION_LIMIT, &4095i32.to_le_bytes());
        t.set(addr::MIN_POSITION_LIMIT, &0i32.to_le_bytes());
        t.set(addr::SHUTDOWN, &[52]);
        t.set(addr::STATUS_RETURN_LEVEL, &[2]);
        t.set(addr::GOAL_POSITION, &2048i32.to_le_bytes());
        t.set(addr::PRESENT_POSITION, &2048i32.to_le_bytes());
        t
    }

    pub(crate) fn set(&mut self, a: u16, bytes: &[u8]) {
        self.memory[a as usize..a as usize + bytes.len()].copy_from_slice(bytes);
    }
    pub(crate) fn i32_at(&self, a: u16) -> i32 {
        let a = a as usize;
        i32::from_le_bytes(self.memory[a..a + 4].try_into().unwrap())
    }
    pub(crate) fn u16_at(&self, a: u16) -> u16 {
        let a = a as usize;
        u16::from_le_bytes([self.memory[a], self.memory[a + 1]])
    }

    pub fn torque_enabled(&self) -> bool {
        self.memory[addr::TORQUE_ENABLE as usize] == 1
    }
    pub fn present_position(&self) -> i32 {
        self.i32_at(addr::PRESENT_POSITION)
    }
    pub fn goal_position(&self) -> i32 {
        self.i32_at(addr::GOAL_POSITION)
    }
    pub fn present_current(&self) -> i16 {
        self.u16_at(addr::PRESENT_CURRENT) as i16
    }
    pub fn hardware_errors(&self) -> HardwareErrors {
        HardwareErrors(self.memory[addr::HARDWARE_ERROR_STATUS as usize])
    }
    pub fn set_present_position(&mut self, counts: i32) {
        self.set(addr::PRESENT_POSITION, &counts.to_le_bytes());
    }

    /// Sets hardware error bits; the default shutdown bits (overload, electrical shock,
    /// overheating) switch the torque off, as on the real servo.
    pub fn set_hardware_errors(&mut self, bits: u8) {
        self.memory[addr::HARDWARE_ERROR_STATUS as usize] = bits;
        if bits & self.memory[addr::SHUTDOWN as usize] != 0 {
            self.memory[addr::TORQUE_ENABLE as usize] = 0;
        }
    }

    fn error_byte(&self) -> u8 {
        if self.hardware_errors().is_empty() {
            0
        } else {
            status_error::ALERT
        }
    }

    /// One step of motion (called per instruction received).
    fn step(&mut self) {
        if !self.torque_enabled() {
            self.set(addr::PRESENT_CURRENT, &0i16.to_le_bytes());
            return;
        }
        let pos = self.present_position();
        let goal = self.goal_position();
        let mut next = pos + (goal - pos).clamp(-self.speed, self.speed);
        let mut current = 0.0;
        if let Some(c) = self.contact {
            if (pos <= c && next > c) || (pos >= c && next < c) || next == c {
                next = c;
            }
            if next == c && goal != c {
                current = (goal - c) as f64 * self.stiffness;
            }
        }
        let limit = self.u16_at(addr::CURRENT_LIMIT) as f64;
        let current = current.clamp(-limit, limit) as i16;
        self.set_present_position(next);
        self.set(addr::PRESENT_CURRENT, &current.to_le_bytes());
    }

    /// A write from an instruction: the status error number (0 = done).
    fn write(&mut self, a: u16, data: &[u8]) -> u8 {
        let (start, end) = (a as usize, a as usize + data.len());
        if end > addr::TABLE_SIZE || data.is_empty() {
            return status_error::ACCESS;
        }
        // Read-only fields of the range written.
        const READ_ONLY: [(usize, usize); 3] = [(0, 7), (69, 71), (120, 148)];
        if READ_ONLY.iter().any(|&(s, e)| start < e && end > s) {
            return status_error::ACCESS;
        }
        // EEPROM (below 64) is locked while torque is on.
        if start < 64 && self.torque_enabled() {
            return status_error::ACCESS;
        }
        if start <= addr::TORQUE_ENABLE as usize
            && end > addr::TORQUE_ENABLE as usize
            && data[addr::TORQUE_ENABLE as usize - start] == 1
            && !self.hardware_errors().is_empty()
        {
            // After a shutdown only a reboot brings the torque back.
            return status_error::RESULT_FAIL;
        }
        self.memory[start..end].copy_from_slice(data);
        0
    }
}

/// Fault switches. Each count is decremented as it takes effect; each probability applies to
/// every status packet, drawn from the responder's own seeded generator.
#[derive(Debug, Default, Clone)]
pub struct Faults {
    /// Corrupt the CRC of the next n status packets.
    pub corrupt_replies: u32,
    /// Send nothing for the next n status packets.
    pub drop_replies: u32,
    /// Corrupt the CRC of each status packet with this probability.
    pub corrupt_probability: f64,
    /// Drop each status packet with this probability.
    pub drop_probability: f64,
}

/// What the responder received: one entry per valid instruction packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Received {
    pub id: u8,
    pub instruction: u8,
    pub params: Vec<u8>,
}

/// One register write, as a servo received it: the servo, the first address, the bytes, and the
/// status error number of the write (0: done; e.g. 7, access error, refused: nothing changed).
/// A write to a servo not on the bus is not logged (nobody received it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RegisterWrite {
    pub id: u8,
    pub address: u16,
    pub data: Vec<u8>,
    pub error: u8,
}

impl RegisterWrite {
    /// Whether this write covers `address` and was made; then the byte written there.
    pub fn byte_at(&self, address: u16) -> Option<u8> {
        let i = address.checked_sub(self.address)? as usize;
        (self.error == 0)
            .then(|| self.data.get(i).copied())
            .flatten()
    }
}

/// What moves the world before a read is answered: see [`State::sync`].
pub(crate) struct SyncHook(pub(crate) Box<dyn FnMut(&mut State) + Send>);

impl std::fmt::Debug for SyncHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SyncHook")
    }
}

/// The received-packet log keeps at most this many entries (the oldest half is dropped), so
/// that a responder running for hours does not grow without bound.
const LOG_CAP: usize = 100_000;

/// The bus as the servos see it: their control tables, the fault switches and the log.
#[derive(Debug)]
pub(crate) struct State {
    pub(crate) servos: BTreeMap<u8, ServoTable>,
    pub(crate) faults: Faults,
    log: Vec<Received>,
    /// Every register write (capped as the log is).
    writes: Vec<RegisterWrite>,
    bad_crc: usize,
    /// Move each servo by [`ServoTable::step`] on every instruction (the plain virtual servos);
    /// off when something else (the simulator of [`crate::virtual_hand`]) moves them.
    toy_motion: bool,
    /// xorshift64* state of the probabilistic faults (never 0).
    rng: u64,
    /// Registered writes (Reg Write) waiting for Action, per servo.
    pending: BTreeMap<u8, (u16, Vec<u8>)>,
    /// Called before every instruction that reads (ping, read, sync, fast sync and bulk read),
    /// with the packets before it already handled: the virtual hand in lockstep steps its world
    /// up to the clock's time here (see `crate::virtual_hand`).
    pub(crate) sync: Option<SyncHook>,
}

impl Default for State {
    fn default() -> Self {
        State {
            servos: BTreeMap::new(),
            faults: Faults::default(),
            log: Vec::new(),
            writes: Vec::new(),
            bad_crc: 0,
            toy_motion: true,
            rng: 0x9E37_79B9_7F4A_7C15,
            pending: BTreeMap::new(),
            sync: None,
        }
    }
}

impl State {
    /// Servos of `model` with these IDs; `toy_motion` as in [`State::toy_motion`]; `seed` seeds
    /// the probabilistic faults.
    pub(crate) fn new(ids: &[u8], model: ServoModel, toy_motion: bool, seed: u64) -> State {
        let mut state = State {
            toy_motion,
            rng: seed ^ 0x9E37_79B9_7F4A_7C15 | 1,
            ..State::default()
        };
        for &id in ids {
            state.servos.insert(id, ServoTable::new(id, model));
        }
        state
    }

    fn uniform(&mut self) -> f64 {
        let mut x = self.rng;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.rng = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Applies the fault switches to one status packet.
    fn emit(&mut self, mut packet: Vec<u8>, out: &mut Vec<u8>) {
        if self.faults.drop_replies > 0 {
            self.faults.drop_replies -= 1;
            return;
        }
        if self.faults.drop_probability > 0.0 && self.uniform() < self.faults.drop_probability {
            return;
        }
        let mut corrupt = false;
        if self.faults.corrupt_replies > 0 {
            self.faults.corrupt_replies -= 1;
            corrupt = true;
        } else if self.faults.corrupt_probability > 0.0
            && self.uniform() < self.faults.corrupt_probability
        {
            corrupt = true;
        }
        if corrupt {
            let n = packet.len();
            packet[n - 1] ^= 0x5A;
        }
        out.extend_from_slice(&packet);
    }

    /// Whether servo `id` sends a status packet for `instruction` at its status return level
    /// (address 68: 0 answers ping only, 1 ping and reads, 2 everything).
    fn answers(&self, id: u8, instruction: u8) -> bool {
        let level = self.servos[&id].memory[addr::STATUS_RETURN_LEVEL as usize];
        match instruction {
            inst::PING => true,
            inst::READ | inst::SYNC_READ | inst::FAST_SYNC_READ | inst::BULK_READ => level >= 1,
            _ => level >= 2,
        }
    }

    /// One servo's write (Write, Reg Write's Action, Sync/Bulk Write) with the side effects the
    /// firmware has: a reboot-only torque after a shutdown, and so on (see [`ServoTable::write`]).
    fn write_servo(&mut self, id: u8, a: u16, data: &[u8]) -> Option<u8> {
        let error = self.servos.get_mut(&id).map(|s| s.write(a, data))?;
        if self.writes.len() >= LOG_CAP {
            self.writes.drain(..LOG_CAP / 2);
        }
        self.writes.push(RegisterWrite {
            id,
            address: a,
            data: data.to_vec(),
            error,
        });
        Some(error)
    }

    /// Runs the sync hook, if any (see [`State::sync`]).
    pub(crate) fn catch_up(&mut self) {
        if let Some(mut hook) = self.sync.take() {
            (hook.0)(self);
            self.sync = Some(hook);
        }
    }

    pub(crate) fn handle(&mut self, p: packet::Packet) -> Vec<u8> {
        if self.log.len() >= LOG_CAP {
            self.log.drain(..LOG_CAP / 2);
        }
        self.log.push(Received {
            id: p.id,
            instruction: p.instruction,
            params: p.params.clone(),
        });
        if self.toy_motion {
            for s in self.servos.values_mut() {
                s.step();
            }
        }
        if matches!(
            p.instruction,
            inst::PING | inst::READ | inst::SYNC_READ | inst::FAST_SYNC_READ | inst::BULK_READ
        ) {
            self.catch_up();
        }
        let mut out = Vec::new();
        let ids: Vec<u8> = if p.id == BROADCAST_ID {
            self.servos.keys().copied().collect()
        } else if self.servos.contains_key(&p.id) {
            vec![p.id]
        } else {
            return out; // nobody with this ID on the bus
        };
        let u16_at = |i: usize| -> Option<u16> {
            Some(u16::from_le_bytes([
                *p.params.get(i)?,
                *p.params.get(i + 1)?,
            ]))
        };
        match p.instruction {
            inst::PING => {
                for id in ids {
                    let s = &self.servos[&id];
                    let mut params = s.memory[0..2].to_vec();
                    params.push(s.memory[addr::FIRMWARE_VERSION as usize]);
                    let pk = packet::status(id, s.error_byte(), &params);
                    self.emit(pk, &mut out);
                }
            }
            inst::READ if p.id != BROADCAST_ID => {
                let id = p.id;
                let s = &self.servos[&id];
                let pk = match (u16_at(0), u16_at(2)) {
                    (Some(a), Some(n)) if a as usize + n as usize <= addr::TABLE_SIZE => {
                        packet::status(
                            id,
                            s.error_byte(),
                            &s.memory[a as usize..a as usize + n as usize],
                        )
                    }
                    (Some(_), Some(_)) => packet::status(id, status_error::ACCESS, &[]),
                    _ => packet::status(id, status_error::DATA_LENGTH, &[]),
                };
                if self.answers(id, inst::READ) {
                    self.emit(pk, &mut out);
                }
            }
            inst::WRITE | inst::REG_WRITE => {
                let Some(a) = u16_at(0) else {
                    if p.id != BROADCAST_ID && self.answers(p.id, p.instruction) {
                        let pk = packet::status(p.id, status_error::DATA_LENGTH, &[]);
                        self.emit(pk, &mut out);
                    }
                    return out;
                };
                for id in ids {
                    let code = if p.instruction == inst::WRITE {
                        self.write_servo(id, a, &p.params[2..]).unwrap_or(0)
                    } else {
                        self.pending.insert(id, (a, p.params[2..].to_vec()));
                        0
                    };
                    let e = code | self.servos[&id].error_byte();
                    if p.id != BROADCAST_ID && self.answers(id, p.instruction) {
                        let pk = packet::status(id, e, &[]);
                        self.emit(pk, &mut out);
                    }
                }
            }
            inst::ACTION => {
                for id in ids {
                    if let Some((a, data)) = self.pending.remove(&id) {
                        self.write_servo(id, a, &data);
                    }
                    if p.id != BROADCAST_ID && self.answers(id, inst::ACTION) {
                        let e = self.servos[&id].error_byte();
                        let pk = packet::status(id, e, &[]);
                        self.emit(pk, &mut out);
                    }
                }
            }
            inst::SYNC_READ if p.id == BROADCAST_ID => {
                if let (Some(a), Some(n)) = (u16_at(0), u16_at(2)) {
                    let (a, n) = (a as usize, n as usize);
                    for &id in &p.params[4..] {
                        if let Some(s) = self.servos.get(&id) {
                            if a + n <= addr::TABLE_SIZE && self.answers(id, inst::SYNC_READ) {
                                let pk = packet::status(id, s.error_byte(), &s.memory[a..a + n]);
                                self.emit(pk, &mut out);
                            }
                        }
                    }
                }
            }
            inst::FAST_SYNC_READ if p.id == BROADCAST_ID => {
                // One status packet from ID 0xFE: per servo its error, ID and data, with a CRC
                // between servos (the running CRC of the packet so far, as the daisy chain
                // computes it) and the packet's own CRC at the end. Not byte-stuffed, as the
                // SDK reads it. A servo missing from the chain breaks it: no reply at all.
                if let (Some(a), Some(n)) = (u16_at(0), u16_at(2)) {
                    let (a, n) = (a as usize, n as usize);
                    let want = &p.params[4..];
                    if a + n <= addr::TABLE_SIZE
                        && !want.is_empty()
                        && want.iter().all(|id| self.servos.contains_key(id))
                        && want
                            .iter()
                            .all(|&id| self.answers(id, inst::FAST_SYNC_READ))
                    {
                        let k = want.len();
                        let len = (1 + k * (n + 4)) as u16;
                        let mut pk = packet::HEADER.to_vec();
                        pk.push(BROADCAST_ID);
                        pk.extend_from_slice(&len.to_le_bytes());
                        pk.push(inst::STATUS);
                        for (j, id) in want.iter().enumerate() {
                            let s = &self.servos[id];
                            pk.push(s.error_byte());
                            pk.push(*id);
                            pk.extend_from_slice(&s.memory[a..a + n]);
                            if j + 1 < k {
                                let crc = packet::crc16(0, &pk);
                                pk.extend_from_slice(&crc.to_le_bytes());
                            }
                        }
                        let crc = packet::crc16(0, &pk);
                        pk.extend_from_slice(&crc.to_le_bytes());
                        self.emit(pk, &mut out);
                    }
                }
            }
            inst::BULK_READ if p.id == BROADCAST_ID => {
                for item in p.params.chunks(5) {
                    if item.len() < 5 {
                        break;
                    }
                    let id = item[0];
                    let a = u16::from_le_bytes([item[1], item[2]]) as usize;
                    let n = u16::from_le_bytes([item[3], item[4]]) as usize;
                    if let Some(s) = self.servos.get(&id) {
                        if a + n <= addr::TABLE_SIZE && self.answers(id, inst::BULK_READ) {
                            let pk = packet::status(id, s.error_byte(), &s.memory[a..a + n]);
                            self.emit(pk, &mut out);
                        }
                    }
                }
            }
            inst::SYNC_WRITE if p.id == BROADCAST_ID => {
                if let (Some(a), Some(n)) = (u16_at(0), u16_at(2)) {
                    let n = n as usize;
                    for chunk in p.params[4..].chunks(n + 1) {
                        if chunk.len() == n + 1 {
                            self.write_servo(chunk[0], a, &chunk[1..]);
                        }
                    }
                }
            }
            inst::BULK_WRITE if p.id == BROADCAST_ID => {
                let mut rest = &p.params[..];
                while rest.len() >= 5 {
                    let id = rest[0];
                    let a = u16::from_le_bytes([rest[1], rest[2]]);
                    let n = u16::from_le_bytes([rest[3], rest[4]]) as usize;
                    if rest.len() < 5 + n {
                        break;
                    }
                    self.write_servo(id, a, &rest[5..5 + n]);
                    rest = &rest[5 + n..];
                }
            }
            inst::REBOOT if p.id != BROADCAST_ID => {
                let s = self.servos.get_mut(&p.id).unwrap();
                s.memory[addr::HARDWARE_ERROR_STATUS as usize] = 0;
                s.memory[addr::TORQUE_ENABLE as usize] = 0;
                if self.answers(p.id, inst::REBOOT) {
                    let pk = packet::status(p.id, 0, &[]);
                    self.emit(pk, &mut out);
                }
            }
            _ => {
                if p.id != BROADCAST_ID {
                    let pk = packet::status(p.id, status_error::INSTRUCTION, &[]);
                    self.emit(pk, &mut out);
                }
            }
        }
        out
    }
}

/// Virtual servos answering on a pseudo-terminal, on their own thread until dropped.
pub struct VirtualServos {
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    path: PathBuf,
    /// The client side, kept open so the master never sees a hang-up between clients.
    _slave: SerialPort,
}

impl std::fmt::Debug for VirtualServos {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VirtualServos")
            .field("path", &self.path)
            .finish()
    }
}

impl VirtualServos {
    /// Starts servos of `model` with these IDs on a new pseudo-terminal.
    pub fn spawn(ids: &[u8], model: ServoModel) -> io::Result<Self> {
        Self::spawn_state(State::new(ids, model, true, 0))
    }

    /// Starts the responder on a new pseudo-terminal for a prepared bus state.
    pub(crate) fn spawn_state(state: State) -> io::Result<Self> {
        let (master, slave) = SerialPort::pair()?;
        let path = pty_path(&slave)?;
        let state = Arc::new(Mutex::new(state));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (state, stop) = (state.clone(), stop.clone());
            std::thread::Builder::new()
                .name("virtual-servos".into())
                .spawn(move || respond(master, state, stop))?
        };
        Ok(VirtualServos {
            state,
            stop,
            thread: Some(thread),
            path,
            _slave: slave,
        })
    }

    /// The shared bus state, for what moves the servos (the simulator thread).
    pub(crate) fn shared(&self) -> Arc<Mutex<State>> {
        self.state.clone()
    }

    /// The client side's device path (`/dev/pts/N`), to open like a USB serial adapter.
    pub fn path(&self) -> &std::path::Path {
        &self.path
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `f` on one servo's table (panics if there is no such servo).
    pub fn with_servo<T>(&self, id: u8, f: impl FnOnce(&mut ServoTable) -> T) -> T {
        f(self
            .lock()
            .servos
            .get_mut(&id)
            .expect("no such virtual servo"))
    }

    /// Runs `f` on one servo's table if that servo is on the bus (one lock: the servo never
    /// leaves the bus meanwhile).
    pub fn try_with_servo<T>(&self, id: u8, f: impl FnOnce(&mut ServoTable) -> T) -> Option<T> {
        self.lock().servos.get_mut(&id).map(f)
    }

    /// Changes the fault switches.
    pub fn faults(&self, f: impl FnOnce(&mut Faults)) {
        f(&mut self.lock().faults)
    }

    /// Takes a servo off the bus (it no longer answers anything); returns its table.
    pub fn remove(&self, id: u8) -> Option<ServoTable> {
        self.lock().servos.remove(&id)
    }

    /// Puts a servo (back) on the bus.
    pub fn insert(&self, id: u8, table: ServoTable) {
        self.lock().servos.insert(id, table);
    }

    /// The instruction packets received so far (and clears the log).
    pub fn take_log(&self) -> Vec<Received> {
        std::mem::take(&mut self.lock().log)
    }

    /// The register writes received so far (and clears that log), oldest first.
    pub fn take_writes(&self) -> Vec<RegisterWrite> {
        std::mem::take(&mut self.lock().writes)
    }

    /// The register writes received so far, oldest first (the log is kept).
    pub fn writes(&self) -> Vec<RegisterWrite> {
        self.lock().writes.clone()
    }

    /// In lockstep (a virtual hand on a simulated clock), steps the world to the clock's time
    /// now, as every read does; otherwise nothing.
    pub fn catch_up(&self) {
        self.lock().catch_up()
    }

    /// How many instruction packets had a bad CRC (and were ignored, as a servo does).
    pub fn bad_crc_count(&self) -> usize {
        self.lock().bad_crc
    }
}

impl Drop for VirtualServos {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The device path of a pty's slave side.
fn pty_path(port: &SerialPort) -> io::Result<PathBuf> {
    use std::os::unix::io::AsRawFd;
    std::fs::read_link(format!("/proc/self/fd/{}", port.as_raw_fd()))
}

fn respond(mut port: SerialPort, state: Arc<Mutex<State>>, stop: Arc<AtomicBool>) {
    let _ = port.set_read_timeout(Duration::from_millis(10));
    let mut buf: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 512];
    while !stop.load(Ordering::SeqCst) {
        match port.read(&mut chunk) {
            Ok(0) => continue,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e)
                if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock =>
            {
                continue
            }
            Err(_) => {
                // EIO while no client has the slave open: wait and retry.
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
        }
        loop {
            match packet::parse(&buf) {
                Parsed::Incomplete => break,
                Parsed::Garbage(n) => {
                    buf.drain(..n);
                }
                Parsed::BadCrc { consumed, .. } => {
                    buf.drain(..consumed);
                    state.lock().unwrap_or_else(|e| e.into_inner()).bad_crc += 1;
                }
                Parsed::Packet(p, consumed) => {
                    buf.drain(..consumed);
                    if p.instruction == inst::STATUS {
                        continue; // our own echo would never come back on a pty; ignore
                    }
                    let out = state.lock().unwrap_or_else(|e| e.into_inner()).handle(p);
                    if !out.is_empty() && port.write_all(&out).is_err() {
                        break;
                    }
                }
            }
        }
    }
}
