#!/usr/bin/env python3
"""Independent reference for the MIT mini-cheetah CAN protocol, for the Rust cross-check.

Written from the protocol description, not from the Rust code: exact rational arithmetic
(fractions.Fraction) and integer bit operations.

  command: position 16 bits, velocity / kp / kd / torque 12 bits each;
           u = round_half_up((x - min) * (2^bits - 1) / (max - min)) after clamping x to
           [min, max]; bytes b0 = p>>8, b1 = p&0xFF, b2 = v>>4, b3 = (v&0xF)<<4 | kp>>8,
           b4 = kp&0xFF, b5 = kd>>4, b6 = (kd&0xF)<<4 | t>>8, b7 = t&0xFF.
           A frame equal to FF FF FF FF FF FF FF {FC,FD,FE} (a special frame) has its
           torque integer replaced by 0xFFB.
  reply:   b0 = id, p = b1<<8 | b2, v = b3<<4 | b4>>4, t = (b4&0xF)<<8 | b5;
           x = min + u * (max - min) / (2^bits - 1).

Output, one vector per line (floats as repr, which round-trips exactly):
  CMD <model> <p> <v> <kp> <kd> <t> <8 bytes hex> <clamp mask> <collision 0|1>
      clamp mask bits: 1 position, 2 velocity, 4 kp, 8 kd, 16 torque
  RPL <model> <6 bytes hex> <id> <p_int> <v_int> <t_int> <p> <v> <t>
"""
import random
from fractions import Fraction

# (position, velocity, kp, kd, torque) ranges, typed from the sources:
# mini-cheetah: bgkatz/motorcontrol main.c defaults and can.h; AK: CubeMars manual V1.0.8 §5.3.
MODELS = {
    "mini-cheetah": ((-12.5, 12.5), (-65.0, 65.0), (0.0, 500.0), (0.0, 5.0), (-18.0, 18.0)),
    "ak80-6": ((-12.5, 12.5), (-76.0, 76.0), (0.0, 500.0), (0.0, 5.0), (-12.0, 12.0)),
    "ak70-10": ((-12.5, 12.5), (-50.0, 50.0), (0.0, 500.0), (0.0, 5.0), (-25.0, 25.0)),
}
BITS = (16, 12, 12, 12, 12)


def encode_field(x, lo, hi, bits):
    x, lo, hi = Fraction(x), Fraction(lo), Fraction(hi)
    clamped = x < lo or x > hi
    x = min(max(x, lo), hi)
    full = (1 << bits) - 1
    scaled = (x - lo) * full / (hi - lo)
    # round half up: floor(scaled + 1/2)
    u = (2 * scaled.numerator + scaled.denominator) // (2 * scaled.denominator)
    return u, clamped


def pack_command(model, values):
    ints, mask = [], 0
    for i, (x, (lo, hi), bits) in enumerate(zip(values, MODELS[model], BITS)):
        u, c = encode_field(x, lo, hi, bits)
        ints.append(u)
        if c:
            mask |= 1 << i
    p, v, kp, kd, t = ints

    def to_bytes(t):
        return bytes([p >> 8, p & 0xFF, v >> 4, ((v & 0xF) << 4) | (kp >> 8), kp & 0xFF,
                      kd >> 4, ((kd & 0xF) << 4) | (t >> 8), t & 0xFF])

    data = to_bytes(t)
    collision = data[:7] == b"\xff" * 7 and data[7] in (0xFC, 0xFD, 0xFE)
    if collision:
        data = to_bytes(0xFFB)
    return data, mask, collision


def decode_field(u, lo, hi, bits):
    lo, hi = Fraction(lo), Fraction(hi)
    return float(lo + u * (hi - lo) / ((1 << bits) - 1))


def unpack_reply(model, data):
    assert len(data) == 6
    ident = data[0]
    p = (data[1] << 8) | data[2]
    v = (data[3] << 4) | (data[4] >> 4)
    t = ((data[4] & 0xF) << 8) | data[5]
    (pr, vr, _, _, tr) = MODELS[model]
    return ident, p, v, t, decode_field(p, *pr, 16), decode_field(v, *vr, 12), decode_field(t, *tr, 12)


def command_inputs(model, rng):
    ranges = MODELS[model]
    fixed = []
    fixed.append(tuple(lo for lo, _ in ranges))                       # every minimum
    fixed.append(tuple(hi for _, hi in ranges))                       # every maximum (FF..FF FF)
    fixed.append(tuple((lo + hi) / 2 for lo, hi in ranges))           # midpoints
    fixed.append(tuple(0.0 for _ in ranges))
    fixed.append(tuple(hi + 1.0 for _, hi in ranges))                 # above: clamped
    fixed.append(tuple(lo - 1.0 for lo, _ in ranges))                 # below: clamped
    fixed.append((1e300, -1e300, 1e300, -1e300, 1e300))               # far outside
    # Every field at full scale, torque k steps below: k = 1..3 collide with special frames.
    t_lo, t_hi = ranges[4]
    for k in range(0, 6):
        t = t_hi - k * (t_hi - t_lo) / 4095
        fixed.append(tuple(hi for _, hi in ranges[:4]) + (t,))
    out = list(fixed)
    for _ in range(300):
        vals = []
        for lo, hi in ranges:
            span = hi - lo
            vals.append(rng.uniform(lo - 0.1 * span, hi + 0.1 * span))
        out.append(tuple(vals))
    return out


def main():
    rng = random.Random(20240611)
    for model in MODELS:
        for values in command_inputs(model, rng):
            data, mask, collision = pack_command(model, values)
            print("CMD", model, *(repr(float(x)) for x in values), data.hex(), mask, int(collision))
        replies = [bytes(6), bytes([0x7F]) + b"\xff" * 5, bytes([1, 0x80, 0x00, 0x80, 0x08, 0x00])]
        replies += [bytes(rng.randrange(256) for _ in range(6)) for _ in range(200)]
        for data in replies:
            ident, p, v, t, pf, vf, tf = unpack_reply(model, data)
            print("RPL", model, data.hex(), ident, p, v, t, repr(pf), repr(vf), repr(tf))


if __name__ == "__main__":
    main()
