"""A client of the virtual hand written with ROBOTIS's official Dynamixel SDK (`pip install
dynamixel-sdk`), as a user's own script would drive real XM430 servos.

Usage: sdk_client.py PORT. Prints one JSON object of what it read; exits 3 (with a note on
stderr) when the SDK is not installed, 1 on a failed check.
"""

import json
import sys
import time

try:
    from dynamixel_sdk import (
        COMM_SUCCESS,
        GroupBulkRead,
        GroupSyncRead,
        GroupSyncWrite,
        PacketHandler,
        PortHandler,
    )
except ImportError as e:  # the Rust test skips on exit code 3
    print(f"dynamixel_sdk is not importable: {e}", file=sys.stderr)
    sys.exit(3)

# The SDK waits 2 × LATENCY_TIMER + 2 ms (16 ms: the FTDI default of a U2D2) plus the bytes'
# time for a status packet. The virtual hand answers from a thread of a process that a loaded
# 2-core machine may not schedule for longer than that: "There is no status packet!" in 1 of
# 10 runs beside a second build (scripts/stress_hand_tests.sh, 2026-12-16). What this test checks is the
# protocol, not the latency, so it allows 100 ms (as a user would on a USB hub that buffers).
import dynamixel_sdk.port_handler  # noqa: E402

dynamixel_sdk.port_handler.LATENCY_TIMER = 100

# Control table of the XM430 (Protocol 2.0), from the e-manual.
MODEL_NUMBER = 0
OPERATING_MODE = 11
TORQUE_ENABLE = 64
HARDWARE_ERROR_STATUS = 70
GOAL_POSITION = 116
PRESENT_CURRENT = 126
PRESENT_POSITION = 132
XM430_W350 = 1020
IDS = (1, 2)


def check(cond, what):
    if not cond:
        print(f"check failed: {what}", file=sys.stderr)
        sys.exit(1)


def ok(ph, result, error, what):
    check(result == COMM_SUCCESS, f"{what}: {ph.getTxRxResult(result)}")
    check(error == 0, f"{what}: {ph.getRxPacketError(error)}")


def signed(v, bits):
    return v - (1 << bits) if v >= 1 << (bits - 1) else v


def main():
    port = PortHandler(sys.argv[1])
    ph = PacketHandler(2.0)
    check(port.openPort(), "open the port")
    check(port.setBaudRate(57600), "set the baud rate")
    out = {}

    # Ping each servo, and all at once.
    for i in IDS:
        model, result, error = ph.ping(port, i)
        ok(ph, result, error, f"ping {i}")
        out[f"ping_{i}"] = model
    found, result = ph.broadcastPing(port)
    check(result == COMM_SUCCESS, f"broadcast ping: {ph.getTxRxResult(result)}")
    out["broadcast"] = sorted(found.keys())
    _, result, _ = ph.ping(port, 3)
    out["ping_3_timeout"] = result != COMM_SUCCESS

    for i in IDS:
        model, result, error = ph.read2ByteTxRx(port, i, MODEL_NUMBER)
        ok(ph, result, error, f"model number of {i}")
        out[f"model_{i}"] = model
        hw, result, error = ph.read1ByteTxRx(port, i, HARDWARE_ERROR_STATUS)
        ok(ph, result, error, f"hardware error status of {i}")
        out[f"hardware_{i}"] = hw
        # Current-based position mode (EEPROM: torque must be off), then torque on.
        ok(ph, *ph.write1ByteTxRx(port, i, OPERATING_MODE, 5), f"operating mode of {i}")
        ok(ph, *ph.write1ByteTxRx(port, i, TORQUE_ENABLE, 1), f"torque on {i}")
        v, result, error = ph.read1ByteTxRx(port, i, TORQUE_ENABLE)
        ok(ph, result, error, f"torque enable of {i}")
        out[f"torque_{i}"] = v
    # Writing a read-only field is refused with the access error (7).
    _, error = ph.write2ByteTxRx(port, 1, MODEL_NUMBER, 0)
    out["read_only_error"] = error
    # EEPROM with torque on: refused too.
    _, error = ph.write1ByteTxRx(port, 1, OPERATING_MODE, 3)
    out["eeprom_error"] = error

    start = {}
    for i in IDS:
        p, result, error = ph.read4ByteTxRx(port, i, PRESENT_POSITION)
        ok(ph, result, error, f"present position of {i}")
        start[i] = signed(p, 32)
    out["start"] = [start[i] for i in IDS]

    # Goal position by sync write: 200 counts (17.6°) closed, then let the fingers get there.
    goal = {i: start[i] + 200 for i in IDS}
    sw = GroupSyncWrite(port, ph, GOAL_POSITION, 4)
    for i in IDS:
        check(sw.addParam(i, list(goal[i].to_bytes(4, "little", signed=True))), "sync write param")
    check(sw.txPacket() == COMM_SUCCESS, "sync write")
    out["goal"] = [goal[i] for i in IDS]
    time.sleep(1.0)

    # Present current, velocity and position of both, in one sync read.
    sr = GroupSyncRead(port, ph, PRESENT_CURRENT, 10)
    for i in IDS:
        check(sr.addParam(i), "sync read param")
    result = sr.txRxPacket()
    check(result == COMM_SUCCESS, f"sync read: {ph.getTxRxResult(result)}")
    for i in IDS:
        check(sr.isAvailable(i, PRESENT_CURRENT, 2), f"sync read data of {i}")
        out[f"current_{i}"] = signed(sr.getData(i, PRESENT_CURRENT, 2), 16)
        out[f"position_{i}"] = signed(sr.getData(i, PRESENT_POSITION, 4), 32)

    # The same through fast sync read (one status packet for both) and bulk read.
    if hasattr(sr, "fastSyncRead"):
        result = sr.fastSyncRead()
        check(result == COMM_SUCCESS, f"fast sync read: {ph.getTxRxResult(result)}")
        out["fast_position"] = [signed(sr.getData(i, PRESENT_POSITION, 4), 32) for i in IDS]
    br = GroupBulkRead(port, ph)
    for i in IDS:
        check(br.addParam(i, PRESENT_POSITION, 4), "bulk read param")
    result = br.txRxPacket()
    check(result == COMM_SUCCESS, f"bulk read: {ph.getTxRxResult(result)}")
    out["bulk_position"] = [signed(br.getData(i, PRESENT_POSITION, 4), 32) for i in IDS]

    # Torque off: the current reads 0.
    for i in IDS:
        ok(ph, *ph.write1ByteTxRx(port, i, TORQUE_ENABLE, 0), f"torque off {i}")
    time.sleep(0.05)
    for i in IDS:
        c, result, error = ph.read2ByteTxRx(port, i, PRESENT_CURRENT)
        ok(ph, result, error, f"present current of {i}")
        out[f"current_off_{i}"] = signed(c, 16)
    port.closePort()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
