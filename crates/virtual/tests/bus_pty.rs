//! The real client (`DxlBus` on `dynamixel2`, `ServoHand`) against virtual XM430 servos on a
//! pseudo-terminal: every byte goes through a serial port, as with a U2D2.

use std::time::Duration;

use proprio_hand::packet::inst;
use proprio_hand::servo::{addr, counts_to_rad};
use proprio_hand::{
    Bus, BusConfig, DxlBus, Hand, HandConfig, HandError, HardwareErrors, ServoHand, ServoModel,
};
use proprio_virtual::virtual_servo::VirtualServos;

const CFG: BusConfig = BusConfig {
    timeout: Duration::from_millis(100),
    retries: 2,
};

fn setup() -> (VirtualServos, DxlBus) {
    let v = VirtualServos::spawn(&[1, 2], ServoModel::XM430_W350).unwrap();
    let bus = DxlBus::open(v.path(), 57600, CFG).unwrap();
    (v, bus)
}

#[test]
fn ping_read_write_over_a_pty() {
    let (v, mut bus) = setup();
    let p = bus.ping(1).unwrap();
    assert_eq!((p.id, p.model_number, p.alert), (1, 1020, false));
    assert_eq!(bus.ping(2).unwrap().model_number, 1020);
    match bus.ping(3) {
        Err(HandError::Timeout { id: 3, .. }) => {}
        other => panic!("{other:?}"),
    }
    // Present position is 2048, 4 bytes little-endian.
    let r = bus.read(1, addr::PRESENT_POSITION, 4).unwrap();
    assert_eq!(r.data, 2048i32.to_le_bytes());
    assert!(!bus
        .write(2, addr::GOAL_POSITION, &512i32.to_le_bytes())
        .unwrap());
    assert_eq!(v.with_servo(2, |s| s.goal_position()), 512);
    // A value containing the header pattern FF FF FD is byte-stuffed both ways: dynamixel2
    // stuffs the write, the responder unstuffs it; the responder stuffs the reply, dynamixel2
    // unstuffs it.
    let tricky = [0xFF, 0xFF, 0xFD, 0x00];
    bus.write(1, addr::GOAL_POSITION, &tricky).unwrap();
    assert_eq!(
        v.with_servo(1, |s| s.goal_position()),
        i32::from_le_bytes(tricky)
    );
    assert_eq!(bus.read(1, addr::GOAL_POSITION, 4).unwrap().data, tricky);
    bus.write(1, addr::GOAL_POSITION, &2048i32.to_le_bytes())
        .unwrap();
    // Read-only and EEPROM-with-torque-on writes are refused with an access error.
    match bus.write(1, addr::MODEL_NUMBER, &[0, 0]) {
        Err(HandError::Instruction { id: 1, code: 7 }) => {}
        other => panic!("{other:?}"),
    }
    bus.write(1, addr::TORQUE_ENABLE, &[1]).unwrap();
    assert!(matches!(
        bus.write(1, addr::OPERATING_MODE, &[5]),
        Err(HandError::Instruction { code: 7, .. })
    ));
    // The ping that timed out was sent 1 + retries times.
    let log = v.take_log();
    let pings3 = log
        .iter()
        .filter(|r| r.id == 3 && r.instruction == inst::PING)
        .count();
    assert_eq!(pings3, 1 + CFG.retries as usize);
}

#[test]
fn sync_read_and_sync_write_are_one_transaction_each() {
    let (v, mut bus) = setup();
    v.with_servo(1, |s| s.set_present_position(166));
    v.with_servo(2, |s| s.set_present_position(2079));
    v.take_log();
    let r = bus.sync_read(&[1, 2], addr::PRESENT_POSITION, 4).unwrap();
    assert_eq!(r[0].data, 166i32.to_le_bytes());
    assert_eq!(r[1].data, 2079i32.to_le_bytes());
    // Asking in the other order returns replies in that order.
    let r = bus.sync_read(&[2, 1], addr::PRESENT_POSITION, 4).unwrap();
    assert_eq!((r[0].id, r[1].id), (2, 1));
    bus.sync_write(
        addr::GOAL_POSITION,
        &[
            (1, 150i32.to_le_bytes().to_vec()),
            (2, 170i32.to_le_bytes().to_vec()),
        ],
    )
    .unwrap();
    // sync write has no reply: a ping afterwards makes sure the responder has handled it.
    bus.ping(1).unwrap();
    assert_eq!(v.with_servo(1, |s| s.goal_position()), 150);
    assert_eq!(v.with_servo(2, |s| s.goal_position()), 170);
    let log = v.take_log();
    let kinds: Vec<u8> = log.iter().map(|r| r.instruction).collect();
    assert_eq!(
        kinds,
        [
            inst::SYNC_READ,
            inst::SYNC_READ,
            inst::SYNC_WRITE,
            inst::PING
        ]
    );
    // The e-manual's sync read and sync write parameters.
    assert_eq!(log[0].params, [0x84, 0x00, 0x04, 0x00, 0x01, 0x02]);
    assert_eq!(
        log[2].params,
        [0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00, 0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00]
    );
}

#[test]
fn corrupt_and_dropped_replies_are_retried() {
    let (v, mut bus) = setup();
    v.faults(|f| f.corrupt_replies = 1);
    assert_eq!(
        bus.read(1, addr::PRESENT_POSITION, 4).unwrap().data,
        2048i32.to_le_bytes()
    );
    v.faults(|f| f.drop_replies = 2);
    assert_eq!(bus.ping(2).unwrap().model_number, 1020);
    // In a sync read, servo 1's reply lost: servo 2's still counts, and the retry completes.
    v.faults(|f| f.drop_replies = 1);
    let r = bus.sync_read(&[1, 2], addr::PRESENT_POSITION, 4).unwrap();
    assert_eq!(r.len(), 2);
    // More faults than retries: a clear error.
    v.faults(|f| f.corrupt_replies = 10);
    match bus.read(1, addr::PRESENT_POSITION, 4) {
        Err(HandError::Crc { id: 1, .. }) => {}
        other => panic!("{other:?}"),
    }
    v.faults(|f| f.corrupt_replies = 0);
    let log = v.take_log();
    // 2 reads (1 corrupt + retry), 3 pings (2 dropped), 2 sync reads, 3 failing reads.
    assert_eq!(log.len(), 2 + 3 + 2 + 3);
    // The client's packets always had a good CRC.
    assert_eq!(v.bad_crc_count(), 0);
}

#[test]
fn hand_reads_si_units_and_commands_positions() {
    let (v, bus) = setup();
    let mut hand = ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap();
    assert_eq!(hand.models(), &[ServoModel::XM430_W350; 2]);
    // Set up: torque off, current-based position mode (5).
    assert_eq!(
        v.with_servo(1, |s| s.memory[addr::OPERATING_MODE as usize]),
        5
    );
    let names: Vec<String> = hand.channels().into_iter().map(|c| c.name).collect();
    assert_eq!(
        names,
        [
            "motor1.angle",
            "motor2.angle",
            "motor1.torque",
            "motor2.torque"
        ]
    );
    hand.enable().unwrap();
    assert!(v.with_servo(1, |s| s.torque_enabled()));
    // An object stops finger 2 at count 2548 (0.767 rad).
    v.with_servo(2, |s| s.contact = Some(2548));
    hand.command_angles(&[0.5, 1.0]).unwrap();
    let mut s = hand.read_state().unwrap();
    for _ in 0..40 {
        s = hand.read_state().unwrap();
    }
    assert_eq!(s.raw_positions, vec![2048 + 326, 2548]);
    assert!((s.angles[0] - 0.5).abs() < 0.002, "{:?}", s.angles);
    assert!((s.angles[1] - counts_to_rad(2548)).abs() < 1e-12);
    assert_eq!(s.raw_currents[0], 0);
    // Squeezing 1.0 rad = 652 counts goal vs 500 at contact: 152 * 2 = 304 units.
    assert_eq!(s.raw_currents[1], 304);
    let nm = 304.0 * 2.69e-3 * 4.1 / 2.3;
    assert!((s.torques[1] - nm).abs() < 1e-9);
    assert_eq!(s.to_row().len(), 4);
    // Commands are clamped to the angle limits (default: counts 0..=4095) and must be finite.
    hand.command_angles(&[10.0, 0.0]).unwrap();
    hand.read_state().unwrap();
    assert_eq!(v.with_servo(1, |s| s.goal_position()), 4095);
    assert!(matches!(
        hand.command_angles(&[f64::NAN, 0.0]),
        Err(HandError::Invalid(_))
    ));
    assert!(matches!(
        hand.command_angles(&[0.0]),
        Err(HandError::Invalid(_))
    ));
    hand.stop().unwrap();
    hand.read_state().unwrap();
    assert!(!v.with_servo(1, |s| s.torque_enabled()));
    assert!(!v.with_servo(2, |s| s.torque_enabled()));
}

#[test]
fn overload_stops_the_hand_with_torque_off() {
    let (v, bus) = setup();
    let mut hand = ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap();
    hand.enable().unwrap();
    v.with_servo(2, |s| s.set_hardware_errors(HardwareErrors::OVERLOAD));
    let e = hand.read_state().unwrap_err();
    match e.cause() {
        HandError::Hardware { id: 2, errors } => assert!(errors.overload()),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        e,
        HandError::Stopped {
            torque_off: None,
            ..
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("servo 2") && msg.contains("overload") && msg.contains("torque off"),
        "{msg}"
    );
    // Both servos were switched off (servo 2 by its own shutdown, servo 1 by the hand).
    std::thread::sleep(Duration::from_millis(50));
    assert!(!v.with_servo(1, |s| s.torque_enabled()));
    assert!(!v.with_servo(2, |s| s.torque_enabled()));
    // A new session refuses a servo that still reports the error.
    drop(hand);
    let bus = DxlBus::open(v.path(), 57600, CFG).unwrap();
    match ServoHand::connect(bus, HandConfig::openhand([1, 2])) {
        Err(HandError::Hardware { id: 2, .. }) => {}
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_servo_is_named_and_a_lost_servo_stops_the_hand() {
    let (v, bus) = setup();
    let t2 = v.remove(2).unwrap();
    match ServoHand::connect(bus, HandConfig::openhand([1, 2])) {
        Err(HandError::Missing { ids, found }) => assert_eq!((ids, found), (vec![2], vec![1])),
        other => panic!("{other:?}"),
    }
    v.insert(2, t2);
    let bus = DxlBus::open(v.path(), 57600, CFG).unwrap();
    let mut hand = ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap();
    hand.enable().unwrap();
    // Servo 2 is unplugged mid-session: retries fail, the hand stops, torque off on servo 1.
    let t2 = v.remove(2).unwrap();
    let e = hand.read_state().unwrap_err();
    assert!(
        matches!(e.cause(), HandError::Timeout { id: 2, .. }),
        "{e:?}"
    );
    std::thread::sleep(Duration::from_millis(50));
    assert!(!v.with_servo(1, |s| s.torque_enabled()));
    assert!(t2.torque_enabled()); // it never heard the torque off: it was unplugged
                                  // A servo of another model is refused.
    let w = VirtualServos::spawn(&[1, 2], ServoModel::MX64_2).unwrap();
    let bus = DxlBus::open(w.path(), 57600, CFG).unwrap();
    match ServoHand::connect(bus, HandConfig::openhand([1, 2])) {
        Err(HandError::WrongModel {
            id: 1,
            model_number: 311,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
}

/// Why `DxlBus::sync_read` is written on `dynamixel2`'s raw calls: its own `sync_read` (0.9.1)
/// returns `Ok` with fewer replies when one is lost, so that a caller indexing replies by
/// position would read the wrong servo's data.
#[test]
fn dynamixel2_sync_read_hides_a_lost_reply() {
    let v = VirtualServos::spawn(&[1, 2], ServoModel::XM430_W350).unwrap();
    let mut raw = dynamixel2::Bus::open(v.path(), 57600).unwrap();
    v.faults(|f| f.drop_replies = 1);
    let r = raw.sync_read(&[1, 2], addr::PRESENT_POSITION, 4).unwrap();
    assert!(r.len() < 2, "{r:?}");
    // Ours reports it (after retries) or recovers; never a short list.
    let mut bus = DxlBus::open(v.path(), 57600, BusConfig { retries: 0, ..CFG }).unwrap();
    v.faults(|f| f.drop_replies = 1);
    assert!(matches!(
        bus.sync_read(&[1, 2], addr::PRESENT_POSITION, 4),
        Err(HandError::Timeout { id: 1, .. })
    ));
}

/// The README's safety claim: `--current-limit` is written to each servo's Current Limit
/// (address 38, two bytes), with the torque off; without it the servos keep theirs.
#[test]
fn the_current_limit_is_written_to_address_38_of_every_servo() {
    let read_limit = |v: &VirtualServos, id: u8| {
        let a = addr::CURRENT_LIMIT as usize;
        v.with_servo(id, |s| u16::from_le_bytes([s.memory[a], s.memory[a + 1]]))
    };
    let (v, bus) = setup();
    let before = read_limit(&v, 1);
    let hand = ServoHand::connect(bus, HandConfig::openhand([1, 2])).unwrap();
    assert_eq!((read_limit(&v, 1), read_limit(&v, 2)), (before, before));
    drop(hand);

    let (v, bus) = setup();
    assert_ne!(before, 400, "the test needs a limit other than the servo's");
    let cfg = HandConfig {
        current_limit: Some(400),
        ..HandConfig::openhand([1, 2])
    };
    let _hand = ServoHand::connect(bus, cfg).unwrap();
    for id in [1, 2] {
        assert_eq!(read_limit(&v, id), 400, "servo {id}");
        assert!(!v.with_servo(id, |s| s.torque_enabled()));
    }
    // On the wire: one write of [400 as u16 LE] at address 38 per servo.
    let writes: Vec<_> = v
        .take_log()
        .into_iter()
        .filter(|r| r.instruction == inst::WRITE)
        .filter(|r| r.params.first().copied() == Some(38) && r.params.get(1) == Some(&0))
        .collect();
    assert_eq!(writes.len(), 2, "{writes:?}");
    for w in &writes {
        assert_eq!(&w.params[2..], &400u16.to_le_bytes());
    }
}

/// Data with a run of three `FF` before an `FD` (`FF FF FF FD`: a present current of -1 beside
/// a velocity of -1, sensor noise at rest) is stuffed by the servo as the e-manual says, and
/// `dynamixel2`'s unstuffing leaves the stuffing byte in; `DxlBus::sync_read` still returns
/// the data asked for (it failed every retry while the values stayed, as they do in
/// simulated time). The register write log records the write that put the data there.
#[test]
fn a_sync_read_of_data_needing_byte_stuffing_after_three_ff_comes_back_whole() {
    let (v, mut bus) = setup();
    let tricky = [0xFF, 0xFF, 0xFF, 0xFD];
    for id in [1, 2] {
        bus.write(id, addr::GOAL_POSITION, &tricky).unwrap();
    }
    let replies = bus.sync_read(&[1, 2], addr::GOAL_POSITION, 4).unwrap();
    for r in &replies {
        assert_eq!(r.data, tricky, "servo {}", r.id);
    }
    // (and with the retries off: the first reply is read whole)
    let mut bus = DxlBus::open(v.path(), 57600, BusConfig { retries: 0, ..CFG }).unwrap();
    let r = bus.sync_read(&[1, 2], addr::GOAL_POSITION, 4).unwrap();
    assert_eq!(r[1].data, tricky);
    let writes = v.take_writes();
    let goals: Vec<_> = writes
        .iter()
        .filter(|w| w.address == addr::GOAL_POSITION)
        .collect();
    assert_eq!(goals.len(), 2, "{writes:?}");
    assert!(goals.iter().all(|w| w.data == tricky && w.error == 0));
    assert_eq!(goals[1].byte_at(addr::GOAL_POSITION + 3), Some(0xFD));
    // A refused write is logged with its error and changes nothing: EEPROM with torque on.
    bus.write(1, addr::TORQUE_ENABLE, &[1]).unwrap();
    assert!(bus.write(1, addr::OPERATING_MODE, &[5]).is_err());
    let w = v.take_writes();
    assert_eq!(w.len(), 2, "{w:?}");
    assert_eq!(w[0].byte_at(addr::TORQUE_ENABLE), Some(1));
    assert_eq!((w[1].address, w[1].error), (addr::OPERATING_MODE, 7));
    assert_eq!(w[1].byte_at(addr::OPERATING_MODE), None);
}
