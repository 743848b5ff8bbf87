# ruff: noqa: E501 — the MJCF templates read best one XML element per line.
"""Generate the forwarder's MJCF from `ForwarderGeometry`, menagerie style.

Two files, as in mujoco_menagerie: ``forwarder830.xml`` (the machine: default classes,
bodies, joints, named motor actuators, sensors) and ``scene.xml`` (includes the machine
and adds ground, light, the logs and the ``home`` keyframe — the keyframe lives in the
scene because the logs' free joints are part of qpos). Both are generated text, so the
dimensions have one source; `write_model_files` refreshes the copies kept in
``sims/models/forwarder830/`` and a test checks they match.

Collision groups (contype/conaffinity bits) keep the contact set small and meaningful:

    1 ground    2 machine (frames, cab, bunk, stakes, gate)    4 crane links
    8 grapple (link, rotator, grapple, claws)    16 logs    32 wheels

Wheels (bit 2 by default) touch ground and logs; the other machine geoms touch grapple
and logs; crane links touch logs only (they never rub the machine they are mounted on);
the claws do not touch each other, so closed claws may cross under a thin log.

``lean=True`` (opt-in, not the shipped files) builds a cheaper variant measured in
``benchmarks/forwarder_engine_vs_loop.py --lean``: each wheel's cylinder (bit 32)
touches only logs and the grapple, and a sphere of the wheel's radius (``tread_*``)
touches the ground, one contact under the axle instead of the cylinder's two (16 → 8);
and sleeping is enabled, so a log at rest on the ground leaves the solver until
something awake touches it (the machine, driven by ``ctrl``, never sleeps). Either
change alone left a placed log rolling on the bunk 3 s after release, so the lean model
also gives the stakes rolling friction (`SUPPORT_FRICTION`; ground and bunks have it in
both); the default keeps the cylinder wheels and no sleeping (see benchmarks/README.md
for the measurements).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from sims.forwarder.geometry import ForwarderGeometry

MODEL_DIR = Path(__file__).resolve().parent.parent / "models" / "forwarder830"
MACHINE_FILE = "forwarder830.xml"
SCENE_FILE = "scene.xml"

# Bits, see the module docstring.
GROUND, MACHINE, CRANE, GRAPPLE, LOG, WHEEL = 1, 2, 4, 8, 16, 32

# What a log rests on resists rolling (condim 6, rolling friction 0.02 m, about 0.15 of
# the weight at a log's radius): the ground and the bunks in both models, with lean=True
# also the stakes. Without it a log set rolling on the bunk keeps rolling, and one the
# grapple nudges on the ground rolls away at constant speed (dry runs: 30–114 m, out of
# the crane's reach, in 4 of 180 forwarder trials). Wheels and treads have priority, so
# wheel–ground contacts stay condim 3 with the friction they mixed to before.
SUPPORT_FRICTION = "0.9 0.005 0.02"
GROUND_FRICTION = "0.8 0.01 0.02"

WHEELS: tuple[str, ...] = (
    "wheel_fl1",
    "wheel_fl2",
    "wheel_fr1",
    "wheel_fr2",
    "wheel_rl1",
    "wheel_rl2",
    "wheel_rr1",
    "wheel_rr2",
)
# Actuated joints in spec order; "claw" is a tendon over both claw hinges.
ACTUATED: tuple[str, ...] = (
    "slew",
    "boom",
    "arm",
    "telescope",
    "rotator",
    "claw",
    "steer",
    *WHEELS,
)


@dataclass(frozen=True, kw_only=True)
class LogShape:
    """One log: total length (end to end, capsule caps included) and radius, metres."""

    length: float
    radius: float

    def __post_init__(self) -> None:
        if not (self.radius > 0 and self.length > 2 * self.radius):
            raise ValueError(f"a log needs radius > 0 and length > 2·radius, got {self}")


def _v(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def _box_inertia(mass: float, half: Sequence[float]) -> str:
    a, b, c = (2 * h for h in half)
    return _v(mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12)


def _inertial(pos: Sequence[float], mass: float, half: Sequence[float]) -> str:
    return (
        f'<inertial pos="{_v(*pos)}" mass="{mass:.6g}" diaginertia="{_box_inertia(mass, half)}"/>'
    )


def _box(name: str, center: Sequence[float], half: Sequence[float], cls: str = "", **kw) -> str:
    c = f' class="{cls}"' if cls else ""
    extra = "".join(f' {k}="{v}"' for k, v in kw.items())
    return f'<geom name="{name}"{c} type="box" pos="{_v(*center)}" size="{_v(*half)}"{extra}/>'


def claw_points(g: ForwarderGeometry) -> list[tuple[float, float]]:
    """(y, z) points of the left claw's arc in the grapple frame, pivot first.

    The arc's centre lies below the pivots; at claw angle 0 the tip reaches just past
    the grapple's centre line, so negative angles let the two claws cross.
    """
    r = g.claw_arc_radius
    start = math.acos(g.claw_pivot_y / r)  # the pivot is on the arc
    zc = g.claw_pivot_z - r * math.sin(start)
    angles = np.linspace(start, math.radians(-105.0), 5)
    return [(r * math.cos(a), zc + r * math.sin(a)) for a in angles]


def grasp_centre_z(g: ForwarderGeometry) -> float:
    """Height of the claw arcs' centre in the grapple frame: where a held log sits."""
    r = g.claw_arc_radius
    return g.claw_pivot_z - r * math.sin(math.acos(g.claw_pivot_y / r))


def _claw(g: ForwarderGeometry, side: str) -> str:
    s = 1.0 if side == "l" else -1.0
    pts = claw_points(g)
    py, pz = pts[0]
    segs = []
    for k, ((y0, z0), (y1, z1)) in enumerate(itertools.pairwise(pts)):
        dy, dz = s * (y1 - y0), z1 - z0
        length = math.hypot(dy, dz)
        phi = math.atan2(-dy, dz)  # rotate the box's z onto the segment (about x)
        cy, cz = s * ((y0 + y1) / 2 - py), (z0 + z1) / 2 - pz
        half = (g.claw_half_width, g.claw_thickness / 2, length / 2 + g.claw_thickness / 2)
        segs.append(
            f'<geom name="claw_{side}{k}" class="grapple" type="box" pos="{_v(0, cy, cz)}" '
            f'size="{_v(*half)}" euler="{_v(phi, 0, 0)}" rgba="0.85 0.55 0.1 1"/>'
        )
    cy = s * (np.mean([p[0] for p in pts]) - py)
    cz = np.mean([p[1] for p in pts]) - pz
    m = g.claw_mass
    lo, hi = g.claw_range
    return f"""
            <body name="claw_{side}" pos="{_v(0, s * py, pz)}">
              <inertial pos="{_v(0, cy, cz)}" mass="{m:.6g}" diaginertia="{_v(m * 0.05, m * 0.03, m * 0.03)}"/>
              <joint name="claw_{side}" class="claw" axis="{_v(s, 0, 0)}" range="{_v(lo, hi)}"/>
              {chr(10).join("              " + x for x in segs).strip()}
            </body>"""


def _bogie(g: ForwarderGeometry, name: str, x: float, y: float, wheels: tuple[str, str]) -> str:
    half = g.bogie_spacing / 2
    w = "".join(
        f"""
        <body name="{wn}" pos="{_v(dx, 0, 0)}">
          <inertial pos="0 0 0" mass="{g.wheel_mass:.6g}" diaginertia="{
            _v(
                g.wheel_mass * (3 * g.wheel_radius**2 + g.wheel_width**2) / 12,
                g.wheel_mass * g.wheel_radius**2 / 2,
                g.wheel_mass * (3 * g.wheel_radius**2 + g.wheel_width**2) / 12,
            )
        }"/>
          <joint name="{wn}" class="wheel"/>
          <geom name="{wn}" class="wheel"/>
        </body>"""
        for wn, dx in zip(wheels, (half, -half), strict=True)
    )
    return f"""
      <body name="{name}" pos="{_v(x, y, 0)}">
        {_inertial((0, 0, 0), g.bogie_mass, (half + 0.2, 0.15, 0.2))}
        <joint name="{name}" class="bogie"/>
        <geom class="visual" type="box" size="{_v(half + 0.2, 0.12, 0.18)}" rgba="0.2 0.2 0.2 1"/>{w}
      </body>"""


def machine_xml(g: ForwarderGeometry, *, lean: bool = False) -> str:
    """The machine file: frames, bogies, wheels, crane, grapple, actuators, sensors."""
    xml = _machine_xml(g)
    if not lean:
        return xml
    wheel = f'contype="{MACHINE}" conaffinity="{GROUND | LOG}"'
    tread = f"""
        <default class="tread">
          <geom type="sphere" size="{g.wheel_radius:.6g}" contype="0" conaffinity="{GROUND}"
            priority="1" friction="0.9 0.01 0.001" group="3"/>
        </default>"""
    joint = f'<joint type="hinge" axis="0 1 0" damping="{g.wheel_damping:.6g}" armature="5"/>'
    machine = f'contype="{MACHINE}" conaffinity="{GRAPPLE | LOG}"'
    for old, new in (
        (wheel, f'contype="{WHEEL}" conaffinity="{GRAPPLE | LOG}"'),
        (f"{machine} rgba", f'{machine} condim="6" friction="{SUPPORT_FRICTION}" rgba'),
        (joint, joint + tread),
        (
            'integrator="implicitfast"/>',
            'integrator="implicitfast">\n    <flag sleep="enable"/>\n  </option>',
        ),
        (
            '<body name="rear_frame" childclass="forwarder"',
            '<body name="rear_frame" sleep="never" childclass="forwarder"',
        ),
    ):
        assert old in xml, old
        xml = xml.replace(old, new)
    for w in WHEELS:
        old = f'<geom name="{w}" class="wheel"/>'
        xml = xml.replace(old, f'{old}\n          <geom name="tread_{w[6:]}" class="tread"/>')
    return xml


def _machine_xml(g: ForwarderGeometry) -> str:
    t2 = g.track / 2
    bt = g.bunk_top_z
    stakes, bunks = [], []
    k = 0
    for i, bx in enumerate((*g.bunk_x, *g.bolster_x)):
        # a log set down on three supports rocks onto two and would keep rolling slowly
        # without rolling friction (bark on steel does not roll freely)
        bunks.append(
            _box(
                f"bunk_{i}",
                (bx, 0, bt - 0.08),
                (0.12, g.bunk_half_width, 0.08),
                "machine",
                condim="6",
                friction=SUPPORT_FRICTION,
            )
        )
        for side in (1, -1) if bx in g.bunk_x else ():
            y = side * (g.bunk_half_width - 0.06)
            stakes.append(
                _box(
                    f"stake_{k}",
                    (bx, y, bt + g.stake_height / 2),
                    (0.06, 0.06, g.stake_height / 2),
                    "machine",
                )
            )
            k += 1
    rear_len = 0.5 - (g.bunk_x[-1] - 0.8)
    rear_cx = 0.5 - rear_len / 2
    lo = {n: r for n, r in zip(("slew", "boom", "arm", "telescope"), g.tip_ranges, strict=True)}
    return f"""<mujoco model="forwarder830">
  <!-- Generated by sims/forwarder/model.py from ForwarderGeometry; do not edit by hand. -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="forwarder">
      <geom friction="0.9 0.005 0.0001" solref="0.01 1" rgba="0.75 0.72 0.2 1"/>
      <joint armature="1"/>
      <motor ctrllimited="false" gear="1"/>
      <default class="machine">
        <geom contype="{MACHINE}" conaffinity="{GRAPPLE | LOG}" rgba="0.9 0.75 0.1 1"/>
      </default>
      <default class="wheel">
        <geom type="cylinder" size="{_v(g.wheel_radius, g.wheel_width / 2)}" zaxis="0 1 0"
          contype="{MACHINE}" conaffinity="{GROUND | LOG}" friction="1.0 0.01 0.001"
          priority="1" rgba="0.12 0.12 0.12 1"/>
        <joint type="hinge" axis="0 1 0" damping="{g.wheel_damping:.6g}" armature="5"/>
      </default>
      <default class="bogie">
        <joint type="hinge" axis="0 1 0" range="-0.35 0.35" damping="{g.bogie_damping:.6g}"/>
      </default>
      <default class="crane">
        <geom type="box" contype="{CRANE}" conaffinity="0" rgba="0.95 0.8 0.15 1"/>
        <joint armature="50"/>
      </default>
      <default class="grapple">
        <geom contype="{GRAPPLE}" conaffinity="{GROUND | MACHINE | LOG}" friction="1.0 0.01 0.001"
          rgba="0.3 0.3 0.32 1"/>
        <default class="swing">
          <joint type="hinge" damping="{g.swing_damping:.6g}" frictionloss="{g.swing_friction:.6g}"
            armature="0.05"/>
        </default>
        <default class="claw">
          <joint type="hinge" damping="{g.claw_damping:.6g}" armature="2"/>
        </default>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="rear_frame" childclass="forwarder" pos="{_v(0, 0, g.wheel_radius)}">
      <freejoint name="machine"/>
      {_inertial((rear_cx, 0, 0.35), g.rear_frame_mass, (rear_len / 2, 0.6, 0.35))}
      {_box("rear_frame", (rear_cx, 0, 0.35), (rear_len / 2, 0.5, 0.28), "machine")}
      {_box("pedestal", (0, 0, (g.crane_base_z + 0.6) / 2), (0.45, 0.55, (g.crane_base_z - 0.6) / 2), "machine")}
      {chr(10).join("      " + b for b in bunks).strip()}
      {chr(10).join("      " + s for s in stakes).strip()}
      {_box("gate", (g.gate_x, 0, bt + g.gate_height / 2), (0.06, g.bunk_half_width - 0.1, g.gate_height / 2), "machine")}
      {_bogie(g, "bogie_rl", g.rear_bogie_x, t2, ("wheel_rl1", "wheel_rl2"))}
      {_bogie(g, "bogie_rr", g.rear_bogie_x, -t2, ("wheel_rr1", "wheel_rr2"))}
      <body name="front_frame" pos="{_v(g.articulation_x, 0, 0)}">
        {_inertial((1.3, 0, 0.6), g.front_frame_mass, (1.6, 0.7, 0.5))}
        <joint name="steer" type="hinge" axis="0 0 1" range="{_v(*g.steer_range)}" damping="{g.steer_damping:.6g}" armature="200"/>
        {_box("front_frame", (1.3, 0, 0.35), (1.5, 0.5, 0.28), "machine")}
        {_box("cab", (0.6, 0, 1.35), (0.6, 0.75, 0.7), "machine", rgba="0.85 0.7 0.1 1")}
        {_box("engine", (2.3, 0, 0.85), (0.8, 0.7, 0.3), "machine")}
        {_bogie(g, "bogie_fl", g.front_bogie_x, t2, ("wheel_fl1", "wheel_fl2"))}
        {_bogie(g, "bogie_fr", g.front_bogie_x, -t2, ("wheel_fr1", "wheel_fr2"))}
      </body>
      <body name="crane_base" pos="{_v(*g.crane_base_pos)}">
        <inertial pos="0 0 0" mass="100" diaginertia="10 10 10"/>
        <body name="column">
          {_inertial((0, 0, g.L1 / 2), g.column_mass, (0.3, 0.3, g.L1 / 2))}
          <joint name="slew" type="hinge" axis="0 0 1" range="{_v(*lo["slew"])}" damping="{g.slew_damping:.6g}" armature="200"/>
          <geom name="column" class="crane" pos="{_v(0, 0, g.L1 / 2)}" size="{_v(0.25, 0.25, g.L1 / 2)}"/>
          <body name="boom" pos="{_v(0, 0, g.L1)}">
            {_inertial((g.L2 / 2, 0, g.D1 / 2), g.boom_mass, (g.L2 / 2, 0.15, 0.22))}
            <joint name="boom" class="crane" type="hinge" axis="0 -1 0" range="{_v(*lo["boom"])}" damping="{g.boom_damping:.6g}"/>
            <geom name="boom" class="crane" pos="{_v(g.L2 / 2, 0, g.D1 / 2)}" size="{_v(g.L2 / 2 + 0.15, 0.14, 0.2)}"/>
            <body name="arm" pos="{_v(g.L2, 0, g.D1)}">
              {_inertial((g.L3 / 2, 0, g.D2 / 2), g.arm_mass, (g.L3 / 2, 0.13, 0.18))}
              <joint name="arm" class="crane" type="hinge" axis="0 -1 0" range="{_v(*lo["arm"])}" damping="{g.arm_damping:.6g}"/>
              <geom name="arm" class="crane" pos="{_v(g.L3 / 2 - 0.15, 0, g.D2 / 2)}" size="{_v(g.L3 / 2 + 0.1, 0.12, 0.16)}"/>
              <body name="telescope" pos="{_v(g.L3, 0, g.D2)}">
                {_inertial((-1.0, 0, 0), g.telescope_mass, (1.1, 0.09, 0.09))}
                <joint name="telescope" class="crane" type="slide" axis="1 0 0" range="{_v(*lo["telescope"])}" damping="{g.telescope_damping:.6g}" armature="20"/>
                <geom name="telescope" class="crane" pos="-1.05 0 0" size="1.1 0.085 0.085"/>
                <site name="tip" pos="0 0 0" size="0.05" rgba="1 0 0 1"/>
                <body name="link">
                  {_inertial((0, 0, -g.link_length / 2), g.link_mass, (0.05, 0.05, g.link_length / 2))}
                  <joint name="swing" class="swing" axis="0 1 0" range="{_v(*g.swing_range)}"/>
                  <geom name="link" class="grapple" type="capsule" fromto="{_v(0, 0, -0.05, 0, 0, -g.link_length)}" size="0.04"/>
                  <body name="rotator_body" pos="{_v(0, 0, -g.link_length)}">
                    {_inertial((0, 0, -g.rotator_length / 2), g.rotator_mass, (0.12, 0.12, g.rotator_length / 2))}
                    <joint name="sway" class="swing" axis="1 0 0" range="{_v(*g.sway_range)}"/>
                    <geom name="rotator" class="grapple" type="cylinder" pos="{_v(0, 0, -g.rotator_length / 2)}" size="{_v(0.11, g.rotator_length / 2 - 0.02)}"/>
                    <body name="grapple" pos="{_v(0, 0, -g.rotator_length)}">
                      {_inertial((0, 0, -0.15), g.grapple_mass, (0.25, 0.18, 0.15))}
                      <joint name="rotator" type="hinge" axis="0 0 1" damping="{g.rotator_damping:.6g}" armature="5"/>
                      <geom name="grapple" class="grapple" type="box" pos="0 0 -0.14" size="0.22 0.16 0.12"/>
                      <site name="grapple" pos="{_v(0, 0, grasp_centre_z(g))}" size="0.04" rgba="0 0 1 1"/>
                      {_claw(g, "l").strip()}
                      {_claw(g, "r").strip()}
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- One grapple cylinder closes both claws: a motor on this tendon turns each. -->
    <fixed name="claw"><joint joint="claw_l" coef="1"/><joint joint="claw_r" coef="1"/></fixed>
  </tendon>

  <equality>
    <joint name="claw_sync" joint1="claw_r" joint2="claw_l" solref="0.01 1"/>
  </equality>

  <contact>
    <exclude body1="rear_frame" body2="front_frame"/>
  </contact>

  <actuator>
{chr(10).join(_actuator(n) for n in ACTUATED)}
  </actuator>

  <sensor>
{chr(10).join(_sensors(n) for n in ACTUATED)}
    <framepos name="tip_pos" objtype="site" objname="tip"/>
    <framepos name="grapple_pos" objtype="site" objname="grapple"/>
    <framequat name="grapple_quat" objtype="site" objname="grapple"/>
  </sensor>
</mujoco>
"""


def _actuator(name: str) -> str:
    # ctrl is the torque/force the motor model computed this substep (gear 1).
    target = 'tendon="claw"' if name == "claw" else f'joint="{name}"'
    return f'    <motor name="{name}" class="forwarder" {target}/>'


def _sensors(name: str) -> str:
    if name == "claw":
        return '    <tendonpos name="claw_pos" tendon="claw"/>\n    <tendonvel name="claw_vel" tendon="claw"/>'
    return (
        f'    <jointpos name="{name}_pos" joint="{name}"/>\n'
        f'    <jointvel name="{name}_vel" joint="{name}"/>'
    )


def default_log_positions(logs: Sequence[LogShape]) -> list[tuple[float, float, float]]:
    """Where the scene file puts the logs before a scenario places them (left side)."""
    return [(-1.0 + 1.5 * i, 5.5 + 0.4 * (i % 2), s.radius) for i, s in enumerate(logs)]


def scene_xml(g: ForwarderGeometry, logs: Sequence[LogShape], home_qpos: str = "") -> str:
    """The scene file: includes the machine, adds ground (resisting rolling, see
    `SUPPORT_FRICTION`), light, logs and ``home``."""
    bodies = []
    for i, (s, p) in enumerate(zip(logs, default_log_positions(logs), strict=True)):
        half = s.length / 2 - s.radius
        bodies.append(
            f'    <body name="log{i}" pos="{_v(*p)}">\n'
            f'      <freejoint name="log{i}"/>\n'
            f'      <geom name="log{i}" type="capsule" fromto="{_v(-half, 0, 0, half, 0, 0)}" '
            f'size="{s.radius:.6g}" density="{g.log_density:.6g}" contype="{LOG}" '
            f'conaffinity="{GROUND | MACHINE | CRANE | GRAPPLE | LOG}" '
            f'friction="0.9 0.02 0.002" solref="0.01 1" rgba="0.55 0.4 0.25 1"/>\n'
            f"    </body>"
        )
    key = (
        f'\n  <keyframe>\n    <key name="home" qpos="{home_qpos}"/>\n  </keyframe>'
        if home_qpos
        else ""
    )
    ground = f'condim="6" friction="{GROUND_FRICTION}"'
    return f"""<mujoco model="forwarder830 scene">
  <!-- Generated by sims/forwarder/model.py; do not edit by hand. -->
  <include file="{MACHINE_FILE}"/>

  <statistic center="0 0 2" extent="14"/>
  <visual>
    <global offwidth="1280" offheight="720" azimuth="120" elevation="-25"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.35 0.45 0.3"
      rgb2="0.3 0.4 0.25" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="4 4"/>
  </asset>

  <worldbody>
    <light pos="0 0 15" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="groundplane" contype="{GROUND}"
      conaffinity="{MACHINE | CRANE | GRAPPLE | LOG}" {ground}/>
{chr(10).join(bodies)}
  </worldbody>{key}
</mujoco>
"""


# The home pose: crane folded out to the left side, grapple hanging, claws open.
HOME_CRANE = {"slew": math.pi / 2, "boom": 0.6, "arm": -1.6, "telescope": 0.3}


def home_qpos(model: mujoco.MjModel, g: ForwarderGeometry) -> np.ndarray:
    """qpos of the ``home`` keyframe for a compiled model (logs at their default places)."""
    q = model.qpos0.copy()
    q[2] = g.wheel_radius - 0.002  # wheels just into the ground so the machine settles
    for name, value in HOME_CRANE.items():
        q[model.joint(name).qposadr[0]] = value
    # Hang the grapple plumb: the first swing hinge undoes the telescope's pitch.
    q[model.joint("swing").qposadr[0]] = HOME_CRANE["boom"] + HOME_CRANE["arm"]
    for side in ("claw_l", "claw_r"):
        q[model.joint(side).qposadr[0]] = 0.8
    return q


def build(
    g: ForwarderGeometry,
    logs: Sequence[LogShape],
    *,
    timestep: float | None = None,
    lean: bool = False,
) -> tuple[mujoco.MjModel, str, str]:
    """Compile the scene for ``logs``; returns the model and the two XML texts."""
    machine = machine_xml(g, lean=lean)
    if timestep is not None:
        machine = machine.replace('timestep="0.002"', f'timestep="{timestep:.9g}"')
    assets = {MACHINE_FILE: machine.encode()}
    draft = mujoco.MjModel.from_xml_string(scene_xml(g, logs), assets)
    qpos = _v(*home_qpos(draft, g))
    scene = scene_xml(g, logs, qpos)
    return mujoco.MjModel.from_xml_string(scene, assets), machine, scene


DEFAULT_LOGS: tuple[LogShape, ...] = (
    LogShape(length=3.6, radius=0.14),
    LogShape(length=3.0, radius=0.12),
    LogShape(length=4.0, radius=0.16),
    LogShape(length=3.3, radius=0.13),
)


def write_model_files(
    g: ForwarderGeometry | None = None, directory: Path = MODEL_DIR
) -> tuple[Path, Path]:
    """Regenerate ``forwarder830.xml`` and ``scene.xml`` in ``directory``."""
    g = g or ForwarderGeometry()
    _, machine, scene = build(g, DEFAULT_LOGS)
    directory.mkdir(parents=True, exist_ok=True)
    paths = (directory / MACHINE_FILE, directory / SCENE_FILE)
    for path, text in zip(paths, (machine, scene), strict=True):
        path.write_text(text)
    return paths


if __name__ == "__main__":
    for p in write_model_files():
        print(p)
