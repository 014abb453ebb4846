#!/usr/bin/env python3
"""Generates locoman.urdf: a Unitree Go1 with two 3-DoF LocoMan manipulators on its front calves.

    python3 generate_urdf.py            # (re)write locoman.urdf beside this script
    python3 generate_urdf.py --check    # exit 1 if locoman.urdf differs from what would be written
    python3 generate_urdf.py --stdout   # print the URDF

The committed locoman.urdf must equal this script's output (a test of locoman-description checks
it). Edit the numbers here, never the URDF.

Where the numbers come from (every constant below says which):
  [design]   shared/DESIGN.md §5 (robot facts) and the LocoMan appendix A (ranges of motion).
  [go1]      the public Unitree Go1 URDF (unitree_ros go1_description), right-front values.
  [xc330]    the ROBOTIS XC330 datasheet (XC330-T288: 23 g, 20 x 34 x 26 mm, stall torque
             0.92 N·m and no-load speed 103 rev/min = 10.8 rad/s at 5 V).
  [estimated] our estimate, with the reasoning next to it.

Frames and conventions:
  * trunk: x forward, y left, z up, origin at the trunk centre (the hips' midpoint).
  * Every leg joint frame has the trunk's orientation at q = 0; a leg points straight down at
    q = 0 (thigh and calf along -z).
  * Manipulator joint 1 sits on the calf's outer side (-y for the right arm on FR, +y for the
    left arm on FL). At q = 0 the arm points along the calf's +z, i.e. folded back up along the
    calf towards the knee: the stowed pose. Both arms use the same positive axes (j1 +y, j2 +x,
    j3 +z); the sign conventions of the real servos are the driver's business.

Mirroring of the Go1 inertial values (given for the right-front leg):
  * left legs (FL, RL) are the mirror image in y of the right legs: the CoM's y and the
    products ixy and iyz change sign, for hip, thigh and calf;
  * rear hips (RR, RL) are the mirror image in x of the front hips (the hip housing faces the
    other way): the CoM's x and the products ixy and ixz change sign. Thighs and calves are the
    same part front and rear (every knee bends backwards), so only the hip is mirrored in x.
  These are proper reflections (I' = S I S with S = diag(±1, ±1, ±1)), so every mirrored inertia
  stays physical.
"""

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUTPUT = HERE / "locoman.urdf"

# ---------------------------------------------------------------------------------------------
# Go1 body and legs
# ---------------------------------------------------------------------------------------------

# [design][go1] hip joint positions from the trunk centre: (+-0.1881, +-0.04675, 0).
HIP_X = 0.1881
HIP_Y = 0.04675
# [design][go1] thigh joint from the hip joint, laterally outwards (-y right legs, +y left).
HIP_TO_THIGH = 0.08
# [design][go1] thigh length: calf joint at (0, 0, -0.213) in the thigh frame.
THIGH_LENGTH = 0.213
# [design][go1] calf length: foot centre at (0, 0, -0.213) in the calf frame.
CALF_LENGTH = 0.213
# [design][go1] foot contact sphere radius.
FOOT_RADIUS = 0.02
# [design] knee pad on each rear calf: a contact sphere at the calf joint. In bimanual
# manipulation the robot kneels on its rear calves (the knee pads and the feet carry it);
# the radius stays under the thigh box's half-thickness (0.017 m) plus a few mm, so that the
# pads touch nothing in the lying pose or a gait.
KNEE_RADIUS = 0.015
# Legs that carry a knee pad.
KNEE_PAD_LEGS = ("RR", "RL")

# [design][go1] joint limits, rad: position (lower, upper), effort N·m, velocity rad/s.
HIP_LIMITS = dict(lower=-0.863, upper=0.863, effort=23.7, velocity=30.1)
THIGH_LIMITS = dict(lower=-0.686, upper=4.501, effort=23.7, velocity=30.1)
CALF_LIMITS = dict(lower=-2.818, upper=-0.888, effort=35.55, velocity=20.06)

# [go1] trunk: mass, CoM and inertia about the CoM (trunk axes).
TRUNK_MASS = 5.204
TRUNK_COM = (0.0223, 0.002, -0.0005)
TRUNK_INERTIA = dict(ixx=0.0168352186, ixy=0.0004636141, ixz=0.0002367952,
                     iyy=0.0656071082, iyz=3.6671e-05, izz=0.0742720659)
# [go1] trunk collision box (the Go1 URDF's simplified collision value), x y z, m.
TRUNK_BOX = (0.3762, 0.0935, 0.114)

# [go1] FR hip link.
HIP_MASS = 0.591
HIP_COM = (-0.005657, -0.008752, -0.000102)
HIP_INERTIA = dict(ixx=0.000334008405, ixy=-1.0826066e-05, ixz=1.290732e-06,
                   iyy=0.000619101213, iyz=1.643194e-06, izz=0.00040057614)
# [go1] hip collision: cylinder (radius, length) with its axis along y at the hip joint.
HIP_CYLINDER = (0.046, 0.04)

# [go1] right thigh link. The sign of the CoM's y is uncertain: different copies of the Go1
# model disagree. We take +0.018054 for right legs (inboard of the thigh joint, where the knee
# motor sits), as in the xacro's `thigh_com_y * mirror` with mirror = -1 for right legs; flipping
# it moves 0.92 kg by 3.6 cm sideways, which matters for the lateral balance of each leg.
THIGH_MASS = 0.92
THIGH_COM = (-0.003342, 0.018054, -0.033451)
THIGH_INERTIA = dict(ixx=0.004431760472, ixy=5.7496807e-05, ixz=-0.000218457134,
                     iyy=0.004485671726, iyz=0.000572001265, izz=0.000740309489)
# [go1] thigh collision box (x, y, z) centred half-way down the thigh (the Go1 URDF's
# 0.213 x 0.0245 x 0.034 box, written axis-aligned instead of rotated by pi/2 about y).
THIGH_BOX = (0.034, 0.0245, THIGH_LENGTH)

# [go1] right calf link.
CALF_MASS = 0.135862
CALF_COM = (0.006197, 0.001408, -0.116695)
CALF_INERTIA = dict(ixx=0.001088793059, ixy=-2.55679e-07, ixz=7.117814e-06,
                    iyy=0.001100428748, iyz=2.077264e-06, izz=2.4787446e-05)
# [go1] calf collision box (x, y, z) centred half-way down the calf (0.213 x 0.016 x 0.016).
CALF_BOX = (0.016, 0.016, CALF_LENGTH)

# [go1] foot: a point-like mass at the foot centre.
FOOT_MASS = 0.06
FOOT_INERTIA = dict(ixx=9.6e-06, ixy=0.0, ixz=0.0, iyy=9.6e-06, iyz=0.0, izz=9.6e-06)

# ---------------------------------------------------------------------------------------------
# LocoMan manipulators
# ---------------------------------------------------------------------------------------------

# [design] joint 1 sits 0.031 m above the foot centre on the calf: z = -0.213 + 0.031 = -0.182.
# [estimated] 0.02 m to the calf's outer side: the calf is about 16 mm wide, plus the
# connector plate and half the servo.
MOUNT_Z = -CALF_LENGTH + 0.031
MOUNT_Y = 0.02
# [design] joint 2 at 0.053 m from joint 1, joint 3 at 0.086 m from joint 2, along the arm (+z).
J1_TO_J2 = 0.053
J2_TO_J3 = 0.086
# [estimated] fingertip centre 0.04 m beyond joint 3: half the gripper servo plus fingers.
J3_TO_GRIPPER = 0.04

# [design] ranges of motion 280, 210, 360 degrees (appendix A, Fig. 12). Joint 1's range is
# placed as -30..250 degrees so that it covers the stowed pose (0, arm folded up along the calf)
# and the working poses around pi (arm pointing down past the foot and forwards); joints 2 and 3
# are centred.
J1_RANGE = (math.radians(-30.0), math.radians(250.0))
J2_RANGE = (-math.radians(105.0), math.radians(105.0))
J3_RANGE = (-math.pi, math.pi)
# [xc330] XC330-T288 class: stall torque 0.92 N·m -> 0.9 N·m; no-load speed 103 rev/min
# (10.8 rad/s) -> 10 rad/s.
ARM_EFFORT = 0.9
ARM_VELOCITY = 10.0

# [xc330] one servo, kg, and its size, m (20 x 34 x 26 mm). Used for the boxes below as
# x = 26 mm, y = 20 mm (across the calf), z = 34 mm (along the arm).
SERVO_MASS = 0.023
SERVO_BOX = (0.026, 0.020, 0.034)

# [estimated] calf connector (3D-printed plate clamped to the calf with the support structure
# holding servo 1's opposite horn), 0.035 kg; its CoM taken on joint 1's axis; inertia of a solid
# 30 x 10 x 50 mm plate. No collision geometry: it lies between the calf and servo 1.
MOUNT_MASS = 0.035
MOUNT_COM = (0.0, 0.0, 0.0)
MOUNT_BOX = (0.030, 0.010, 0.050)

# Servo 1's horns are fixed to the connector (appendix A), so servo 1's body turns with link 1;
# likewise servo 2's body is link 2 and the wrist and gripper servos are link 3. Four servos per
# arm (DESIGN §5).
# [xc330][estimated] link 1: servo 1 + bracket to servo 2 (12 g), CoM 0.02 m along the arm.
LINK1_MASS = SERVO_MASS + 0.012
LINK1_COM = (0.0, 0.0, 0.02)
# [xc330][estimated] link 2: servo 2 + bracket to the wrist (12 g), CoM 0.03 m along the arm.
LINK2_MASS = SERVO_MASS + 0.012
LINK2_COM = (0.0, 0.0, 0.03)
# [xc330][estimated] link 3: wrist servo + gripper servo + fingers and their bracket (15 g),
# CoM 0.02 m beyond joint 3 (between the wrist and the fingertips); inertia of a solid
# 26 x 20 x 52 mm box, the two servos one after the other along the arm (estimated arrangement).
# The simulation (sim-bridge/src/gripper.rs) moves 5 g of it to the gripper's finger on its own
# hinge, taking its mass, CoM and inertia out of this link, so the total stays.
LINK3_MASS = 2 * SERVO_MASS + 0.015
LINK3_COM = (0.0, 0.0, 0.02)
LINK3_BOX = (0.026, 0.020, 0.052)

# [estimated] collision boxes of the arm links (x, y, z) spanning each link along the arm.
LINK1_COLLISION = (0.026, 0.020, J1_TO_J2)
LINK2_COLLISION = (0.026, 0.020, J2_TO_J3)
LINK3_COLLISION = (0.026, 0.020, J3_TO_GRIPPER + 0.005)


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------

def num(x):
    """Shortest text that reads back as the same double; no negative zero."""
    if x == 0.0:
        return "0"
    if x == int(x) and abs(x) < 1e15:
        return str(int(x))
    return repr(float(x))


def vec(v):
    return " ".join(num(x) for x in v)


def mirror(com, inertia, sx, sy):
    """Reflect a CoM and an inertia through the planes x = 0 (sx = -1) and/or y = 0 (sy = -1)."""
    c = (sx * com[0], sy * com[1], com[2])
    i = dict(inertia)
    i["ixy"] = sx * sy * inertia["ixy"]
    i["ixz"] = sx * inertia["ixz"]
    i["iyz"] = sy * inertia["iyz"]
    return c, i


def box_inertia(mass, size):
    """Inertia of a solid box about its centre."""
    x, y, z = size
    return dict(ixx=mass * (y * y + z * z) / 12.0, ixy=0.0, ixz=0.0,
                iyy=mass * (x * x + z * z) / 12.0, iyz=0.0,
                izz=mass * (x * x + y * y) / 12.0)


class Urdf:
    def __init__(self):
        self.lines = []

    def add(self, text=""):
        self.lines.append(text)

    def link(self, name, mass=None, com=(0.0, 0.0, 0.0), inertia=None, collisions=()):
        """collisions: (kind, dims, xyz, rpy) with kind box (size), cylinder (radius, length),
        sphere (radius)."""
        if mass is None and not collisions:
            self.add(f'  <link name="{name}"/>')
            return
        self.add(f'  <link name="{name}">')
        if mass is not None:
            i = inertia
            self.add("    <inertial>")
            self.add(f'      <origin xyz="{vec(com)}" rpy="0 0 0"/>')
            self.add(f'      <mass value="{num(mass)}"/>')
            self.add(f'      <inertia ixx="{num(i["ixx"])}" ixy="{num(i["ixy"])}" '
                     f'ixz="{num(i["ixz"])}" iyy="{num(i["iyy"])}" iyz="{num(i["iyz"])}" '
                     f'izz="{num(i["izz"])}"/>')
            self.add("    </inertial>")
        for kind, dims, xyz, rpy in collisions:
            self.add("    <collision>")
            self.add(f'      <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>')
            if kind == "box":
                geometry = f'<box size="{vec(dims)}"/>'
            elif kind == "cylinder":
                geometry = f'<cylinder radius="{num(dims[0])}" length="{num(dims[1])}"/>'
            elif kind == "sphere":
                geometry = f'<sphere radius="{num(dims[0])}"/>'
            else:
                raise ValueError(kind)
            self.add(f"      <geometry>{geometry}</geometry>")
            self.add("    </collision>")
        self.add("  </link>")

    def joint(self, name, kind, parent, child, xyz, axis=None, limits=None):
        self.add(f'  <joint name="{name}" type="{kind}">')
        self.add(f'    <origin xyz="{vec(xyz)}" rpy="0 0 0"/>')
        self.add(f'    <parent link="{parent}"/>')
        self.add(f'    <child link="{child}"/>')
        if axis is not None:
            self.add(f'    <axis xyz="{vec(axis)}"/>')
        if limits is not None:
            self.add(f'    <limit lower="{num(limits["lower"])}" upper="{num(limits["upper"])}" '
                     f'effort="{num(limits["effort"])}" velocity="{num(limits["velocity"])}"/>')
        self.add("  </joint>")


AXIS_X = (1.0, 0.0, 0.0)
AXIS_Y = (0.0, 1.0, 0.0)
AXIS_Z = (0.0, 0.0, 1.0)
NO_RPY = (0.0, 0.0, 0.0)
ORIGIN = (0.0, 0.0, 0.0)

# Legs in message order (lcm-types joints::NAMES): name, x sign (front +), y sign (left +).
LEGS = (("FR", 1, -1), ("FL", 1, 1), ("RR", -1, -1), ("RL", -1, 1))
# Arms: the leg whose calf carries it, and the outer side's y sign.
ARMS = (("FR", -1), ("FL", 1))


def generate():
    u = Urdf()
    u.add('<?xml version="1.0"?>')
    u.add("<!-- Generated by robot/description/generate_urdf.py: edit that script, not this file."
          " -->")
    u.add('<robot name="locoman">')
    u.add("  <!-- Unitree Go1 trunk and legs -->")
    u.link("trunk", TRUNK_MASS, TRUNK_COM, TRUNK_INERTIA,
           [("box", TRUNK_BOX, ORIGIN, NO_RPY)])

    for leg, sx, sy in LEGS:
        u.add(f"  <!-- {leg} leg -->")
        hip_com, hip_inertia = mirror(HIP_COM, HIP_INERTIA, sx, -sy)
        # The Go1 values are for a right leg (sy = -1): mirror in y when the leg is a left one.
        thigh_com, thigh_inertia = mirror(THIGH_COM, THIGH_INERTIA, 1, -sy)
        calf_com, calf_inertia = mirror(CALF_COM, CALF_INERTIA, 1, -sy)
        u.joint(f"{leg}_hip_joint", "revolute", "trunk", f"{leg}_hip",
                (sx * HIP_X, sy * HIP_Y, 0.0), AXIS_X, HIP_LIMITS)
        # The hip cylinder's axis along y: rotated by pi/2 about x.
        u.link(f"{leg}_hip", HIP_MASS, hip_com, hip_inertia,
               [("cylinder", HIP_CYLINDER, ORIGIN, (math.pi / 2, 0.0, 0.0))])
        u.joint(f"{leg}_thigh_joint", "revolute", f"{leg}_hip", f"{leg}_thigh",
                (0.0, sy * HIP_TO_THIGH, 0.0), AXIS_Y, THIGH_LIMITS)
        u.link(f"{leg}_thigh", THIGH_MASS, thigh_com, thigh_inertia,
               [("box", THIGH_BOX, (0.0, 0.0, -THIGH_LENGTH / 2), NO_RPY)])
        u.joint(f"{leg}_calf_joint", "revolute", f"{leg}_thigh", f"{leg}_calf",
                (0.0, 0.0, -THIGH_LENGTH), AXIS_Y, CALF_LIMITS)
        u.link(f"{leg}_calf", CALF_MASS, calf_com, calf_inertia,
               [("box", CALF_BOX, (0.0, 0.0, -CALF_LENGTH / 2), NO_RPY)])
        u.joint(f"{leg}_foot_joint", "fixed", f"{leg}_calf", f"{leg}_foot",
                (0.0, 0.0, -CALF_LENGTH))
        u.link(f"{leg}_foot", FOOT_MASS, ORIGIN, FOOT_INERTIA,
               [("sphere", (FOOT_RADIUS,), ORIGIN, NO_RPY)])
        if leg in KNEE_PAD_LEGS:
            u.joint(f"{leg}_knee_joint", "fixed", f"{leg}_calf", f"{leg}_knee", ORIGIN)
            u.link(f"{leg}_knee", collisions=[("sphere", (KNEE_RADIUS,), ORIGIN, NO_RPY)])

    arm_limits = [
        dict(lower=lo, upper=hi, effort=ARM_EFFORT, velocity=ARM_VELOCITY)
        for lo, hi in (J1_RANGE, J2_RANGE, J3_RANGE)
    ]
    for leg, sy in ARMS:
        a = f"{leg}_arm"
        u.add(f"  <!-- {'right' if sy < 0 else 'left'} manipulator on the {leg} calf -->")
        u.joint(f"{a}_mount_joint", "fixed", f"{leg}_calf", f"{a}_mount",
                (0.0, sy * MOUNT_Y, MOUNT_Z))
        u.link(f"{a}_mount", MOUNT_MASS, MOUNT_COM, box_inertia(MOUNT_MASS, MOUNT_BOX))
        u.joint(f"{a}_j1_joint", "revolute", f"{a}_mount", f"{a}_link1",
                ORIGIN, AXIS_Y, arm_limits[0])
        u.link(f"{a}_link1", LINK1_MASS, LINK1_COM, box_inertia(LINK1_MASS, SERVO_BOX),
               [("box", LINK1_COLLISION, (0.0, 0.0, J1_TO_J2 / 2), NO_RPY)])
        u.joint(f"{a}_j2_joint", "revolute", f"{a}_link1", f"{a}_link2",
                (0.0, 0.0, J1_TO_J2), AXIS_X, arm_limits[1])
        u.link(f"{a}_link2", LINK2_MASS, LINK2_COM, box_inertia(LINK2_MASS, SERVO_BOX),
               [("box", LINK2_COLLISION, (0.0, 0.0, J2_TO_J3 / 2), NO_RPY)])
        u.joint(f"{a}_j3_joint", "revolute", f"{a}_link2", f"{a}_link3",
                (0.0, 0.0, J2_TO_J3), AXIS_Z, arm_limits[2])
        u.link(f"{a}_link3", LINK3_MASS, LINK3_COM, box_inertia(LINK3_MASS, LINK3_BOX),
               [("box", LINK3_COLLISION, (0.0, 0.0, LINK3_COLLISION[2] / 2), NO_RPY)])
        u.joint(f"{a}_gripper_joint", "fixed", f"{a}_link3", f"{leg}_gripper",
                (0.0, 0.0, J3_TO_GRIPPER))
        u.link(f"{leg}_gripper")

    u.add("</robot>")
    return "\n".join(u.lines) + "\n"


def main(argv):
    text = generate()
    if argv[1:] == ["--stdout"]:
        sys.stdout.write(text)
        return 0
    if argv[1:] == ["--check"]:
        current = OUTPUT.read_text() if OUTPUT.exists() else ""
        if current != text:
            sys.stderr.write(f"{OUTPUT} is out of date: run python3 {Path(__file__).name}\n")
            return 1
        return 0
    if argv[1:]:
        sys.stderr.write(__doc__)
        return 2
    OUTPUT.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
