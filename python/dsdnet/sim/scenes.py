"""MuJoCo scenes built from the task worlds' scenes (generated MJCF).

A scene dict is what ``dsdnet.sim.scene`` returns or what a dataset's ``scenes.json`` holds
(``{"world": "pick-place", "blocks": [...], "target": [x, y], ...}`` or ``{"world":
"cutting", "image_shape": [[x, y], ...], ...}``). Lengths are metres in MuJoCo: one map unit
of pick-and-place is 1 cm (the table's map is 1 m square, a block 6 cm), one object unit of
cutting is 10 cm (an object 5-15 cm wide).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

PICKPLACE_UNIT = 0.01
CUTTING_UNIT = 0.1
BLOCK_SIZE = 6.0
TARGET_RADIUS = 5.0
MAP_SIZE = 100.0
CUTTING_WINDOW = (-0.1, 1.6)

# The drawings' colours (matplotlib 'r', 'y', 'b', 'm') as reflectances relative to the
# table's white: divided by the table's light (the network's flat field), they come back near
# the drawn colours. MuJoCo 3.17.0 renders the table's texture (rgb 0.88 with 0.83 speckles)
# as bright as an untextured material of reflectance 0.63 (measured: 166 against 233 grey
# levels beside a 0.88 patch under the same light), so the objects' reflectances are scaled to
# that white, not to the texture's nominal 0.88.
TABLE_WHITE = 0.88
RENDERED_TABLE_WHITE = 0.63
BLOCK_RGB = {"red": (255, 0, 0), "yellow": (191, 191, 0), "blue": (0, 0, 255)}
TARGET_RGB = (191, 0, 191)
SAND_RGB = (0.76, 0.62, 0.42)


def _reflectance(rgb: Sequence[int], floor: float = 0.02) -> Tuple[float, float, float]:
    return tuple(max(floor, RENDERED_TABLE_WHITE * c / 255.0) for c in rgb)  # type: ignore[return-value]


def _fmt(values: Sequence[float]) -> str:
    return " ".join(f"{v:.6g}" for v in values)


@dataclass
class CameraSettings:
    """A camera: image size, vertical field of view, where it is and where it looks.

    ``eye`` and ``target`` are metres in the scene's world; ``None`` takes the task's
    default (pick-and-place: 1.4 m above the table, pitched ``tilt_deg`` off straight down;
    cutting: a web camera 0.5 m in front of the cutting plane, at 4 cm above the board).
    """

    width: int = 640
    height: int = 480
    fovy_deg: Optional[float] = None
    eye: Optional[Tuple[float, float, float]] = None
    target: Optional[Tuple[float, float, float]] = None
    tilt_deg: float = 4.0
    azimuth_deg: float = 0.0

    def resolved(self, task: str) -> Tuple[float, Tuple[float, ...], Tuple[float, ...], Tuple[float, ...]]:
        """(fovy, eye, target, up) for ``task``'s world."""
        if task == "cutting":
            centre = 0.5 * (CUTTING_WINDOW[0] + CUTTING_WINDOW[1]) * CUTTING_UNIT
            target = self.target or (centre, 0.0, centre)
            eye = self.eye or (centre, -0.5, 0.04)
            fovy = self.fovy_deg or 26.0
            up = (0.0, 0.0, 1.0)
        else:
            centre = 0.5 * MAP_SIZE * PICKPLACE_UNIT
            target = self.target or (centre, centre, 0.0)
            if self.eye is None:
                t, a = math.radians(self.tilt_deg), math.radians(self.azimuth_deg)
                d = 1.4
                eye = (
                    centre + d * math.sin(t) * math.sin(a),
                    centre - d * math.sin(t) * math.cos(a),
                    d * math.cos(t),
                )
            else:
                eye = self.eye
            fovy = self.fovy_deg or 45.0
            up = (0.0, 1.0, 0.0)
        return fovy, tuple(eye), tuple(target), up


def _axes(eye, target, up):
    f = [t - e for t, e in zip(target, eye)]
    n = math.sqrt(sum(v * v for v in f))
    f = [v / n for v in f]
    r = [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    n = math.sqrt(sum(v * v for v in r))
    if n < 1e-9:
        raise ValueError("camera: the up direction is parallel to the viewing direction")
    r = [v / n for v in r]
    u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
    return r, u


def _camera_xml(settings: CameraSettings, task: str) -> str:
    fovy, eye, target, up = settings.resolved(task)
    r, u = _axes(eye, target, up)
    return (
        f'<camera name="photo" mode="fixed" pos="{_fmt(eye)}" xyaxes="{_fmt(r + u)}" '
        f'fovy="{fovy:.6g}"/>'
    )


def _visual(settings: CameraSettings) -> str:
    return f"""
  <visual>
    <global offwidth="{settings.width}" offheight="{settings.height}"/>
    <quality shadowsize="4096"/>
    <headlight ambient="0.32 0.32 0.32" diffuse="0.08 0.08 0.08" specular="0 0 0"/>
  </visual>"""


def pickplace_xml(scene: Dict[str, Any], settings: Optional[CameraSettings] = None) -> str:
    """MJCF of a pick-and-place scene: a textured table, each block a 6 cm cube with mass
    and friction in its colour (a free body), the target a visual-only disc, the overhead
    camera ``photo`` and two shadow-casting lights."""
    settings = settings or CameraSettings()
    u = PICKPLACE_UNIT
    half = BLOCK_SIZE / 2 * u
    blocks = []
    for i, block in enumerate(scene.get("blocks", [])):
        cx = (block["corner"][0] + BLOCK_SIZE / 2) * u
        cy = (block["corner"][1] + BLOCK_SIZE / 2) * u
        rgba = _reflectance(BLOCK_RGB[block["color"]]) + (1.0,)
        blocks.append(
            f'    <body name="block{i}" pos="{_fmt((cx, cy, half + 1e-4))}">\n'
            f'      <freejoint name="block{i}"/>\n'
            f'      <geom name="block{i}" type="box" size="{_fmt((half, half, half))}" '
            f'mass="0.05" friction="1.0 0.01 0.001" rgba="{_fmt(rgba)}" material="matte"/>\n'
            f"    </body>"
        )
    tx, ty = (v * u for v in scene["target"])
    target_rgba = _reflectance(TARGET_RGB) + (1.0,)
    m = MAP_SIZE * u
    return f"""<mujoco model="pickplace">
  <compiler angle="radian"/>
  <option timestep="0.002"/>{_visual(settings)}
  <asset>
    <texture name="table" type="2d" builtin="flat" width="512" height="512"
             rgb1="{_fmt([TABLE_WHITE] * 3)}" rgb2="{_fmt([TABLE_WHITE - 0.04] * 3)}"
             mark="random" random="0.3"/>
    <material name="table" texture="table" texrepeat="4 4" specular="0.05" shininess="0.1"/>
    <material name="matte" specular="0.05" shininess="0.1"/>
  </asset>
  <worldbody>
    <light name="key" pos="{_fmt((0.15 * m, 0.25 * m, 1.6))}" dir="{_fmt((0.25, 0.2, -1.0))}"
           diffuse="0.42 0.42 0.42" specular="0 0 0" castshadow="true" cutoff="60" exponent="1"/>
    <light name="fill" pos="{_fmt((0.9 * m, 0.8 * m, 1.8))}" dir="{_fmt((-0.2, -0.15, -1.0))}"
           diffuse="0.25 0.25 0.25" specular="0 0 0" castshadow="true" cutoff="60" exponent="1"/>
    <geom name="table" type="box" pos="{_fmt((m / 2, m / 2, -0.02))}" size="{_fmt((0.75 * m, 0.75 * m, 0.02))}"
          material="table" friction="1.0 0.01 0.001"/>
    <geom name="target" type="cylinder" pos="{_fmt((tx, ty, 0.0003))}" size="{_fmt((TARGET_RADIUS * u, 0.0003))}"
          rgba="{_fmt(target_rgba)}" material="matte" contype="0" conaffinity="0"/>
    {_camera_xml(settings, "pick-place")}
{chr(10).join(blocks)}
  </worldbody>
</mujoco>
"""


def _area(poly: List[Tuple[float, float]]) -> float:
    return 0.5 * sum(
        poly[i][0] * poly[(i + 1) % len(poly)][1] - poly[(i + 1) % len(poly)][0] * poly[i][1]
        for i in range(len(poly))
    )


def _inside(p, a, b, c) -> bool:
    def side(p1, p2, p3):
        return (p1[0] - p3[0]) * (p2[1] - p3[1]) - (p2[0] - p3[0]) * (p1[1] - p3[1])

    d1, d2, d3 = side(p, a, b), side(p, b, c), side(p, c, a)
    return not ((d1 < 0 or d2 < 0 or d3 < 0) and (d1 > 0 or d2 > 0 or d3 > 0))


def triangulate(poly: List[Tuple[float, float]]) -> List[Tuple[int, int, int]]:
    """Counter-clockwise triangles of a simple polygon (ear clipping)."""
    idx = list(range(len(poly)))
    if _area(poly) < 0:
        idx.reverse()
    tris: List[Tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * len(poly) ** 2:
        guard += 1
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = poly[i0], poly[i1], poly[i2]
            cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
            if cross <= 1e-15:
                continue
            if any(_inside(poly[j], a, b, c) for j in idx if j not in (i0, i1, i2)):
                continue
            tris.append((i0, i1, i2))
            del idx[k]
            break
        else:
            break
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return tris


def _outline(scene: Dict[str, Any]) -> List[Tuple[float, float]]:
    poly = [(float(x), float(y)) for x, y in scene["image_shape"]]
    out: List[Tuple[float, float]] = []
    for p in poly:
        if not out or math.dist(out[-1], p) > 1e-9:
            out.append(p)
    if len(out) > 1 and math.dist(out[0], out[-1]) <= 1e-9:
        out.pop()
    return out


def extruded_mesh(scene: Dict[str, Any], depth: float) -> Tuple[List[float], List[int]]:
    """Vertices and faces of the object's outline (x along x, y up along z, metres),
    extruded from the cutting plane y = 0 back to y = ``depth``."""
    u = CUTTING_UNIT
    poly = _outline(scene)
    n = len(poly)
    tris = triangulate(poly)
    verts: List[float] = []
    for y in (0.0, depth):
        for x, z in poly:
            verts += [x * u, y, z * u]
    faces: List[int] = []
    ccw = _area(poly) > 0
    for a, b, c in tris:
        # Seen from the camera (y < 0) the front face is counter-clockwise in (x, z).
        front = (a, c, b) if ccw else (a, b, c)
        faces += list(front) + [n + front[0], n + front[2], n + front[1]]
    for i in range(n):
        j = (i + 1) % n
        faces += [i, j, n + j, i, n + j, n + i] if ccw else [i, n + j, j, i, n + i, n + j]
    return verts, faces


def cutting_xml(scene: Dict[str, Any], settings: Optional[CameraSettings] = None,
                depth: float = 0.04) -> str:
    """MJCF of a cutting scene: the object as an extruded mesh of its outline,
    sand-coloured, on a dark board before a grey wall, the web camera ``photo`` in front
    of the cutting plane (y = 0) and room light."""
    settings = settings or CameraSettings()
    verts, faces = extruded_mesh(scene, depth)
    sand = SAND_RGB + (1.0,)
    return f"""<mujoco model="cutting">
  <compiler angle="radian"/>
  <option timestep="0.002"/>{_visual(settings)}
  <asset>
    <mesh name="object" vertex="{_fmt(verts)}" face="{' '.join(map(str, faces))}"/>
    <texture name="board" type="2d" builtin="flat" width="256" height="256"
             rgb1="0.22 0.22 0.23" rgb2="0.18 0.18 0.19" mark="random" random="0.3"/>
    <material name="board" texture="board" texrepeat="3 3" specular="0.1"/>
    <material name="wall" rgba="0.56 0.56 0.58 1" specular="0"/>
    <material name="sand" rgba="{_fmt(sand)}" specular="0.02" shininess="0.05"/>
  </asset>
  <worldbody>
    <light name="room" pos="0.1 -0.6 0.7" dir="0 0.6 -0.7" diffuse="0.55 0.55 0.55"
           specular="0 0 0" castshadow="true"/>
    <light name="window" pos="-0.5 -0.3 0.4" dir="0.8 0.4 -0.4" diffuse="0.2 0.2 0.2"
           specular="0 0 0" castshadow="false" directional="true"/>
    <geom name="wall" type="box" pos="0.08 0.45 0.2" size="0.8 0.01 0.5" material="wall"/>
    <geom name="table" type="box" pos="0.08 0.1 -0.045" size="0.8 0.6 0.02" material="wall"/>
    <geom name="board" type="box" pos="0.08 0.02 -0.01" size="0.16 0.12 0.01" material="board"/>
    <geom name="object" type="mesh" mesh="object" material="sand" contype="0" conaffinity="0"/>
    {_camera_xml(settings, "cutting")}
  </worldbody>
</mujoco>
"""


def plane(task: str, height: Optional[float] = None) -> Dict[str, List[float]]:
    """Where the task's frame lies in the world (the calibration's ``plane``): the table's
    map at ``height`` map units above the table (default: the blocks' tops, the faces an
    overhead camera sees), or the cutting plane (the object's front face, y = 0)."""
    if task == "cutting":
        u = CUTTING_UNIT
        return {"origin": [0.0, 0.0, 0.0], "x_axis": [u, 0.0, 0.0], "y_axis": [0.0, 0.0, u]}
    u = PICKPLACE_UNIT
    z = (BLOCK_SIZE if height is None else height) * u
    return {"origin": [0.0, 0.0, z], "x_axis": [u, 0.0, 0.0], "y_axis": [0.0, u, 0.0]}
