"""Drives the Rust Dynamixel emulator with the official ROBOTIS SDK (dynamixel_sdk 4.1.0).

Usage: sdk_check.py PTY_PATH
The emulator must serve IDs 1..8, with servo 8 holding an overload hardware error.
Prints one "OK <check> ..." line per passed check, "TX <name> <hex>" for every instruction
packet the SDK sent (so the Rust side can compare them with its own encoder), and "ALL OK" at
the end; exits non-zero on the first failed check.
"""
import sys
import time

from dynamixel_sdk import (COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler,
                           PortHandler)

MODEL_XC330_T288 = 1220
ADDR_TORQUE, ADDR_HW_ERROR, ADDR_GOAL_CURRENT = 64, 70, 102
ADDR_GOAL_POS, ADDR_PRESENT_POS, ADDR_P_GAIN = 116, 132, 84


def fail(msg):
    print("FAIL " + msg, flush=True)
    sys.exit(1)


def main():
    port = PortHandler(sys.argv[1])
    if not port.openPort():
        fail("open " + sys.argv[1])
    if not port.setBaudRate(1000000):
        fail("baud")
    ph = PacketHandler(2.0)

    captured = []
    original_write = port.writePort

    def recording_write(packet):
        captured.append(bytes(packet))
        return original_write(packet)

    port.writePort = recording_write

    def tx(name):
        print("TX %s %s" % (name, captured[-1].hex()), flush=True)

    def ok(res, err, what):
        if res != COMM_SUCCESS:
            fail("%s: %s" % (what, ph.getTxRxResult(res)))
        if err != 0:
            fail("%s: %s" % (what, ph.getRxPacketError(err)))

    model, res, err = ph.ping(port, 1)
    ok(res, err, "ping")
    tx("ping1")
    if model != MODEL_XC330_T288:
        fail("model %d" % model)
    print("OK ping model=%d" % model, flush=True)

    res, err = ph.write1ByteTxRx(port, 2, ADDR_TORQUE, 1)
    ok(res, err, "write1")
    tx("write1_id2_torque_on")
    v, res, err = ph.read1ByteTxRx(port, 2, ADDR_TORQUE)
    ok(res, err, "read1")
    if v != 1:
        fail("torque read back %d" % v)
    res, err = ph.write2ByteTxRx(port, 2, ADDR_P_GAIN, 768)
    ok(res, err, "write2")
    tx("write2_id2_p768")
    v, res, err = ph.read2ByteTxRx(port, 2, ADDR_P_GAIN)
    ok(res, err, "read2")
    if v != 768:
        fail("P gain read back %d" % v)
    res, err = ph.write4ByteTxRx(port, 2, ADDR_GOAL_POS, 3000)
    ok(res, err, "write4")
    tx("write4_id2_goal3000")
    v, res, err = ph.read4ByteTxRx(port, 2, ADDR_GOAL_POS)
    ok(res, err, "read4")
    tx("read4_id2_goal")
    if v != 3000:
        fail("goal read back %d" % v)
    print("OK read_write_1_2_4", flush=True)

    # Writing EEPROM (operating mode, 11) with torque on is an access error (7).
    res, err = ph.write1ByteTxRx(port, 2, 11, 5)
    if res != COMM_SUCCESS or (err & 0x7F) != 7:
        fail("expected access error, got res=%d err=%d" % (res, err))
    print("OK access_error %s" % ph.getRxPacketError(err), flush=True)

    ids = [1, 2, 3, 4, 5, 6, 7]
    goals = {i: 1000 + 300 * i for i in ids}
    for i in ids:
        ok(*ph.write1ByteTxRx(port, i, ADDR_TORQUE, 1), "torque on %d" % i)
    sw = GroupSyncWrite(port, ph, ADDR_GOAL_POS, 4)
    for i in ids:
        sw.addParam(i, list(goals[i].to_bytes(4, "little")))
    if sw.txPacket() != COMM_SUCCESS:
        fail("sync write")
    tx("syncwrite_goals")
    print("OK sync_write", flush=True)

    time.sleep(0.4)  # the emulator's time constant is 20 ms
    sr = GroupSyncRead(port, ph, ADDR_PRESENT_POS, 4)
    for i in ids:
        sr.addParam(i)
    res = sr.txRxPacket()
    if res != COMM_SUCCESS:
        fail("sync read: " + ph.getTxRxResult(res))
    tx("syncread_pos")
    worst = 0
    for i in ids:
        if not sr.isAvailable(i, ADDR_PRESENT_POS, 4):
            fail("sync read id %d missing" % i)
        worst = max(worst, abs(sr.getData(i, ADDR_PRESENT_POS, 4) - goals[i]))
    if worst > 2:
        fail("present positions off the goals by %d ticks" % worst)
    print("OK sync_read worst_error_ticks=%d" % worst, flush=True)

    res = sr.fastSyncRead()
    if res != COMM_SUCCESS:
        fail("fast sync read: " + ph.getTxRxResult(res))
    tx("fastsyncread_pos")
    for i in ids:
        if abs(sr.getData(i, ADDR_PRESENT_POS, 4) - goals[i]) > 2:
            fail("fast sync read id %d" % i)
    print("OK fast_sync_read", flush=True)

    res, err = ph.reboot(port, 2)
    ok(res, err, "reboot")
    tx("reboot2")
    v, res, err = ph.read1ByteTxRx(port, 2, ADDR_TORQUE)
    ok(res, err, "read after reboot")
    p, res, err = ph.read2ByteTxRx(port, 2, ADDR_P_GAIN)
    ok(res, err, "read gain after reboot")
    if v != 0 or p != 900:
        fail("after reboot torque=%d P=%d, expected RAM defaults 0 and 900" % (v, p))
    print("OK reboot", flush=True)

    v, res, err = ph.read1ByteTxRx(port, 8, ADDR_HW_ERROR)
    if res != COMM_SUCCESS or not (err & 0x80):
        fail("expected the alert bit from id 8, res=%d err=%d" % (res, err))
    print("OK hardware_error alert=%s status70=%d" % (ph.getRxPacketError(err), v), flush=True)

    v, res, err = ph.read1ByteTxRx(port, 9, ADDR_TORQUE)
    if res == COMM_SUCCESS:
        fail("id 9 does not exist but answered")
    print("OK absent_id %s" % ph.getTxRxResult(res), flush=True)

    port.closePort()
    print("ALL OK", flush=True)


if __name__ == "__main__":
    main()
