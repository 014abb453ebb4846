"""Independent Go1 v3.8 low-level test vectors.

Built from the protocol facts alone (comm.h field order; the captured-frame analysis for the
compressed motor slots, the state anchors and the CRC rules), with `struct`, field after field
in order: no offset table is shared with the Rust crate. Prints four lines:

    cmd_values <json>   the LowCmd inputs
    cmd_hex <hex>       the 614-byte LowCmd those inputs give
    state_values <json> the LowState values
    state_hex <hex>     the 820-byte LowState frame
"""
import json
import struct

POLY = 0x04C11DB7


def crc_mpeg2_bitwise(data):
    """CRC-32/MPEG-2, one bit at a time over a byte string."""
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte << 24
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) if crc & 0x80000000 else (crc << 1)
            crc &= 0xFFFFFFFF
    return crc


assert crc_mpeg2_bitwise(b"123456789") == 0x0376E6E7  # catalogue check value


def sdk_crc(frame, covered):
    """crc32_core over the whole little-endian words of frame[:covered]: each word is fed
    most-significant byte first, i.e. as its big-endian bytes."""
    words = struct.unpack("<%dI" % (covered // 4), frame[: covered // 4 * 4])
    return crc_mpeg2_bitwise(b"".join(struct.pack(">I", w) for w in words))


def command_crc_bytes(frame):
    value = bytearray(struct.pack("<I", sdk_crc(frame, 608) ^ 0xEDCAB9DE))
    for a, b in ((1, 2), (0, 3), (0, 2)):  # the capture analysis' swaps
        value[a], value[b] = value[b], value[a]
    return bytes(value)


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def build_cmd():
    joints = []
    for i in range(12):
        joints.append(dict(q=0.1 * i - 0.55, dq=0.3 - 0.05 * i, tau=-1.23 + 0.77 * i,
                           kp=20.0 + 3.3 * i, kd=0.5 + 0.11 * i))
    values = dict(sn=[0x11223344, 0x55667788], version=[1, 2], band_width=[0x3A, 0xC0],
                  joints=joints)
    out = b"\xFE\xEF" + bytes([0xFF, 0])
    out += struct.pack("<2I", *values["sn"]) + struct.pack("<2I", *values["version"])
    out += bytes(values["band_width"])
    for slot in range(20):
        if slot < 12:
            j = joints[slot]
            out += struct.pack("<Bffh", 0x0A, j["q"], j["dq"], int(f32(j["tau"]) * 256))
            out += struct.pack("<HH", int(f32(j["kp"]) * 32), int(f32(j["kd"]) * 16))
            out += bytes(12)
        else:
            out += bytes(27)
    out += bytes(4)    # BmsCmd
    out += bytes(40)   # wirelessRemote
    out += bytes(4)    # reserve
    assert len(out) == 610
    out += command_crc_bytes(out)
    assert len(out) == 614
    return values, out


def build_state():
    motors = []
    for i in range(12):
        motors.append(dict(mode=0x0A, q=-0.4 + 0.21 * i, dq=0.05 * i - 0.3, ddq_raw=-50 + 9 * i,
                           tau_est=(-700 + 123 * i) / 256.0, temperature=30 + i))
    values = dict(
        quaternion=[0.9, 0.1, -0.2, 0.3], gyroscope=[0.01, -0.02, 0.03],
        accelerometer=[0.1, -0.2, 9.81], rpy=[-0.0249, -0.0143, 1.25], imu_temperature=41,
        motors=motors,
        bms=dict(version_h=1, version_l=2, status=3, soc=87, current_ma=-1234, cycle=56,
                 bq_ntc=[25, 26], mcu_ntc=[30, -5], raw_tail=list(range(10))),
        foot_force=[100, -200, 300, -400], foot_force_est=[11, 22, -33, 44], tick=123456789,
        wireless_remote=[(7 * i) % 256 for i in range(40)], reserve=0xDEADBEEF,
        tail=[0xA0 + i for i in range(13)])
    out = b"\xFE\xEF" + bytes([0xFF, 0]) + bytes(8) + bytes(8) + bytes(2)
    out += struct.pack("<4f", *values["quaternion"]) + struct.pack("<3f", *values["gyroscope"])
    out += struct.pack("<3f", *values["accelerometer"]) + struct.pack("<3f", *values["rpy"])
    out += struct.pack("<b", values["imu_temperature"])
    assert len(out) == 75  # the capture's first motor slot
    for slot in range(20):
        if slot < 12:
            m = motors[slot]
            # mode, q, dq, ddq i16, tau_est i16/256, then 10 bytes not decoded, temperature
            # at +23, 8 reserve bytes: 32 bytes.
            out += struct.pack("<Bffhh", m["mode"], m["q"], m["dq"], m["ddq_raw"],
                               int(m["tau_est"] * 256))
            out += bytes(10) + struct.pack("<b", m["temperature"]) + bytes(8)
        else:
            out += bytes(32)
    b = values["bms"]
    out += struct.pack("<4BiH2b2b", b["version_h"], b["version_l"], b["status"], b["soc"],
                       b["current_ma"], b["cycle"], *b["bq_ntc"], *b["mcu_ntc"])
    out += bytes(b["raw_tail"])
    out += struct.pack("<4h", *values["foot_force"]) + struct.pack("<4h", *values["foot_force_est"])
    assert len(out) == 755  # the capture's tick
    out += struct.pack("<I", values["tick"]) + bytes(values["wireless_remote"])
    out += struct.pack("<I", values["reserve"])
    assert len(out) == 803  # the capture's CRC position
    out += struct.pack("<I", sdk_crc(out, 800)) + bytes(values["tail"])
    assert len(out) == 820
    return values, out


cmd_values, cmd = build_cmd()
state_values, state = build_state()
print("cmd_values", json.dumps(cmd_values))
print("cmd_hex", cmd.hex())
print("state_values", json.dumps(state_values))
print("state_hex", state.hex())
