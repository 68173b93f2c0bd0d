"""The robots of the physics scenes, added to the camera issue's MJCF (generated text).

* Pick-and-place: a two-finger parallel gripper on a Cartesian gantry: the wrist (0.5 kg,
  gravity compensated as a robot's controller does) slides on three joints, each driven by
  a force-limited motor under a PD law with velocity feed-forward from the command
  (``Gantry``), at the control rate. Each finger slides on its own joint under a position
  actuator of limited force; the motion's opening DoF (0 closed to 100 open) sets the gap.
* Cutting: a knife (a 1.6 mm steel blade under a handle) on the same kind of gantry, in the
  cutting plane (x along the board, z up). The board's top is the cut depth (y = 0): the
  blade's geom has a contact margin of the cutting judge's depth tolerance with an equal
  gap, so MuJoCo reports an inactive contact (no force) once the blade's edge is within that
  distance of the board, and a real one when it presses on it: the depth plate.

Why a PD-controlled gantry and not a mocap weld: a weld drags the end effector after its
target like a spring with no feed-forward, so it lags by its time constant times the speed
(measured: 2 mm at the bottom of a cut with MuJoCo's default weld, more than the 1 mm the
judge allows), and its force is not limited. A robot's joint controller knows the commanded
velocity and has limited force; the gantry has both, without an inverse-kinematics solver
between the motion and the judge (the task worlds' motions are Cartesian, and no robot
model ships with the pinned MuJoCo wheel).
"""

from __future__ import annotations


from .scenes import BLOCK_SIZE, CUTTING_UNIT, PICKPLACE_UNIT, _fmt

# The gripper's gap (metres between the finger pads) at opening 0 and 100 (a 14 cm stroke, as
# common parallel grippers have): open it clears a 6 cm block by 4 cm a side; closed it would
# meet 1.5 cm inside a block's faces, so a held
# block is squeezed by the actuators' force.
GAP_CLOSED = 0.03
GAP_OPEN = 0.14
# The opening at which the gap is a block's width: below it the fingers hold a block.
GRASP_OPENING = 100.0 * (BLOCK_SIZE * PICKPLACE_UNIT - GAP_CLOSED) / (GAP_OPEN - GAP_CLOSED)
FINGER_KP = 800.0  # N/m: 12 N per finger on a held block
FINGER_FORCE = 20.0  # N, the actuators' limit
# The gantry's PD law: natural frequency (rad/s) and damping ratio of each axis, and the
# motors' force limit (N).
GANTRY_OMEGA = 120.0
GANTRY_DAMPING = 1.0
GANTRY_FORCE = {"pickplace": 60.0, "cutting": 40.0}
PAD_HALF = (0.015, 0.005, 0.025)  # x, y (thickness), z of each finger pad
KNIFE_HALF = (0.0008, 0.035, 0.03)  # the blade: thin along x, across the object, tall
KNIFE_Y = 0.02  # the blade's centre behind the cutting plane (the object is 4 cm deep)


def finger_target(opening: float) -> float:
    """Each finger's joint position (half the gap, metres) for a motion's opening DoF."""
    share = min(1.0, max(0.0, opening / 100.0))
    return 0.5 * (GAP_CLOSED + (GAP_OPEN - GAP_CLOSED) * share)


def _gantry(tool: str, axes: str, force: float) -> tuple:
    """The slide joints of a gantry's tool (one per axis, world-aligned) and their motors."""
    joints = "\n".join(
        f'      <joint name="{tool}_{a}" type="slide" axis="{_fmt([float(a == b) for b in "xyz"])}" '
        f'damping="0.5" armature="0.01" limited="false"/>'
        for a in axes
    )
    motors = "\n".join(
        f'    <motor name="{tool}_{a}" joint="{tool}_{a}" ctrlrange="-{force:g} {force:g}"/>' for a in axes
    )
    return joints, motors


def _insert(xml: str, bodies: str, sections: str, option: str) -> str:
    if "</worldbody>" not in xml or "<option" not in xml:
        raise ValueError("the scene's MJCF has no worldbody or option to add a robot to")
    start = xml.index("<option")
    end = xml.index("/>", start) + 2
    xml = xml[:start] + option + xml[end:]
    xml = xml.replace("</worldbody>", bodies + "\n  </worldbody>" + sections, 1)
    return xml


def _option(timestep: float) -> str:
    return f'<option timestep="{timestep:.6g}" integrator="implicitfast" cone="elliptic"/>'


def pickplace_robot_xml(scene_xml: str, timestep: float) -> str:
    """``scene_xml`` (a pick-and-place scene) with the gantry and its gripper (the episode
    puts them at the motion's start)."""
    px, py, pz = PAD_HALF
    pad_z = BLOCK_SIZE / 2 * PICKPLACE_UNIT
    palm_z = (BLOCK_SIZE + 1.5) * PICKPLACE_UNIT
    grey = "0.32 0.33 0.35 1"

    def finger(side: str, sign: int) -> str:
        # The joint's position is half the gap (0: the pads' inner faces at the centre); the
        # episode sets it to the start's before the first step.
        return f"""
      <body name="finger_{side}" gravcomp="1">
        <joint name="finger_{side}" type="slide" axis="0 {sign} 0" range="0 0.06" damping="6"
               armature="0.001"/>
        <geom name="pad_{side}" type="box" size="{_fmt(PAD_HALF)}" pos="0 {sign * py:.6g} {pad_z:.6g}"
              mass="0.05" friction="1.5 0.02 0.002" condim="4" rgba="{grey}"/>
        <geom name="link_{side}" type="box" size="{px * 0.6:.6g} {py:.6g} {(palm_z - pad_z - pz) / 2:.6g}"
              pos="0 {sign * py:.6g} {(palm_z + pad_z + pz) / 2:.6g}" mass="0.02" contype="0"
              conaffinity="0" rgba="{grey}"/>
      </body>"""

    joints, motors = _gantry("wrist", "xyz", GANTRY_FORCE["pickplace"])
    bodies = f"""
    <body name="wrist" gravcomp="1">
{joints}
      <geom name="palm" type="box" size="0.03 0.07 0.008" pos="0 0 {palm_z + 0.008:.6g}" mass="0.4"
            rgba="{grey}"/>
      <geom name="post" type="cylinder" size="0.012 0.1" pos="0 0 {palm_z + 0.116:.6g}" mass="0.02"
            contype="0" conaffinity="0" rgba="{grey}"/>
      <site name="wrist" pos="0 0 0" size="0.002"/>{finger("l", 1)}{finger("r", -1)}
    </body>"""
    sections = f"""
  <actuator>
{motors}
    <position name="finger_l" joint="finger_l" kp="{FINGER_KP}" forcerange="-{FINGER_FORCE} {FINGER_FORCE}"
              ctrlrange="0 0.06"/>
    <position name="finger_r" joint="finger_r" kp="{FINGER_KP}" forcerange="-{FINGER_FORCE} {FINGER_FORCE}"
              ctrlrange="0 0.06"/>
  </actuator>"""
    return _insert(scene_xml, bodies, sections, _option(timestep))


def cutting_robot_xml(scene_xml: str, timestep: float, depth_tolerance: float) -> str:
    """``scene_xml`` (a cutting scene) with the gantry and its knife (the episode puts it at
    the motion's start) and the depth plate's margin ``depth_tolerance`` (object units)."""
    margin = depth_tolerance * CUTTING_UNIT
    _, by, bz = KNIFE_HALF
    joints, motors = _gantry("knife", "xz", GANTRY_FORCE["cutting"])
    bodies = f"""
    <body name="knife" gravcomp="1">
{joints}
      <geom name="blade" type="box" size="{_fmt(KNIFE_HALF)}" pos="0 {KNIFE_Y:.6g} {bz:.6g}" mass="0.08"
            margin="{margin:.6g}" gap="{margin:.6g}" friction="0.3 0.005 0.0001"
            rgba="0.78 0.79 0.82 1"/>
      <geom name="handle" type="box" size="0.007 {by * 0.8:.6g} 0.012" pos="0 {KNIFE_Y:.6g} {2 * bz + 0.012:.6g}"
            mass="0.06" contype="0" conaffinity="0" rgba="0.18 0.11 0.07 1"/>
      <site name="tip" pos="0 {KNIFE_Y:.6g} 0" size="0.001"/>
    </body>"""
    sections = f"""
  <actuator>
{motors}
  </actuator>
  <sensor>
    <framepos name="tip" objtype="site" objname="tip"/>
  </sensor>"""
    return _insert(scene_xml, bodies, sections, _option(timestep))


def robot_xml(task: str, scene_xml: str, timestep: float, depth_tolerance: float = 0.01) -> str:
    """The physics MJCF of ``task``: the camera scene ``scene_xml`` with its robot."""
    if task == "cutting":
        return cutting_robot_xml(scene_xml, timestep, depth_tolerance)
    return pickplace_robot_xml(scene_xml, timestep)
