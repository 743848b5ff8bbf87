"""The loader's pymunk world, built from `sims.loader2d.dimensions`: the stores, the
gantry (trolley on the rail, hoist mast), the grapple head with its claw cylinder and
two linked claws, and the logs. The order in which bodies, shapes and joints are added
is part of the dynamics (Chipmunk solves them in that order), so it is fixed here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from sims.loader2d.dimensions import (
    CAT_LOG,
    CAT_OTHER,
    CLAW_HINGE,
    CLAW_LENGTH,
    CLAW_LEVER,
    CLAW_LEVER_MID,
    CLAW_OPEN_ANGLE,
    CLAW_STROKE,
    CLAW_TIP_RADIUS,
    CROSSHEAD_PIN,
    DAMPING,
    FINGER,
    FRICTION,
    GRAPPLE_GROUP,
    GRAVITY,
    GROUND,
    HEAD,
    HEAD_BAR,
    HEAD_PLATE,
    HOIST_RANGE,
    LOG,
    LOG_DENSITY,
    MASS,
    POLE,
    POLE_HALF_WIDTH,
    POLE_HEIGHT,
    RAIL_Z,
    ROD_OPEN_Y,
    ROTATOR_RANGE,
    SKID_HALF,
    SKID_OFFSET,
    SKID_TOP,
    STORE_CENTER,
    STORE_HALF_WIDTH,
    TIP,
    TROLLEY_RANGE,
)
from sims.loader2d.scenario import LoaderScenario

Names = dict[pymunk.Shape, str]  # shape → the name its contacts are reported under


@dataclass(frozen=True, kw_only=True)
class LoaderBodies:
    """The machine as built: its space, the shapes' names and the moving bodies."""

    space: pymunk.Space
    names: Names
    trolley: pymunk.Body
    mast: pymunk.Body
    head: pymunk.Body
    rod: pymunk.Body
    claws: tuple[pymunk.Body, pymunk.Body]  # right, left
    tips: tuple[pymunk.Shape, pymunk.Shape]  # the claws' tip pads, right, left


@dataclass(frozen=True, kw_only=True)
class LoaderLogs:
    bodies: tuple[pymunk.Body, ...]
    lengths: tuple[float, ...]
    radii: tuple[float, ...]


def build_machine(hook_x: float, hook_z: float, iterations: int) -> LoaderBodies:
    """A fresh space with the stores and the crane, the hook at (``hook_x``, ``hook_z``)
    and the grapple open."""
    space = pymunk.Space()
    space.gravity = (0.0, -GRAVITY)
    space.iterations = iterations
    names: Names = {}
    _add_stores(space, names)
    trolley, mast = _add_gantry(space, hook_x, hook_z)
    head = _add_head(space, names, mast, (hook_x, hook_z))
    rod = _add_claw_rod(space, head, (hook_x, hook_z))
    claws, tips = _add_claws(space, names, head, rod, (hook_x, hook_z))
    return LoaderBodies(
        space=space,
        names=names,
        trolley=trolley,
        mast=mast,
        head=head,
        rod=rod,
        claws=claws,
        tips=tips,
    )


def _add_stores(space: pymunk.Space, names: Names) -> None:
    """The ground, and per store two skids and two poles (static)."""
    static = space.static_body
    other = pymunk.ShapeFilter(categories=CAT_OTHER)

    def static_shape(shape: pymunk.Shape, name: str, ctype: int, friction: float) -> None:
        shape.collision_type = ctype
        shape.friction = friction
        shape.filter = other
        names[shape] = name
        space.add(shape)

    ground = pymunk.Segment(static, (-5.0, -0.5), (15.0, -0.5), 0.5)
    static_shape(ground, "ground", GROUND, FRICTION["ground"])
    for store, c in STORE_CENTER.items():
        tag = store[-1]
        for side, sx in (("left", -1.0), ("right", 1.0)):
            x = c + sx * SKID_OFFSET
            skid = pymunk.Poly(static, _box(x, SKID_HALF[1], *SKID_HALF), radius=0.0)
            static_shape(skid, "ground", GROUND, FRICTION["ground"])
            px = c + sx * STORE_HALF_WIDTH
            pole = pymunk.Poly(
                static, _box(px, 0.5 * POLE_HEIGHT, POLE_HALF_WIDTH, 0.5 * POLE_HEIGHT)
            )
            static_shape(pole, f"pole_{tag}_{side}", POLE, FRICTION["pole"])


def _add_gantry(
    space: pymunk.Space, hook_x: float, hook_z: float
) -> tuple[pymunk.Body, pymunk.Body]:
    """The trolley on the rail and the hoist mast in it (both prismatic, damped)."""
    static = space.static_body
    # trolley on the rail: prismatic = groove (with stops at its ends) + no rotation
    trolley = pymunk.Body(MASS["trolley"], math.inf)
    trolley.position = (hook_x, RAIL_Z)
    rail = pymunk.GrooveJoint(
        static, trolley, (TROLLEY_RANGE[0], RAIL_Z), (TROLLEY_RANGE[1], RAIL_Z), (0, 0)
    )
    rail_damp = pymunk.DampedSpring(
        static, trolley, (-1000.0, RAIL_Z), (0, 0), 0.0, 0.0, DAMPING["trolley"]
    )
    # hoist mast: vertical groove in the trolley frame; its lower end is the hook (tip)
    mast = pymunk.Body(MASS["mast"], math.inf)
    mast.position = (hook_x, hook_z)
    mast_joint = pymunk.GrooveJoint(
        trolley, mast, (0.0, HOIST_RANGE[0] - RAIL_Z), (0.0, HOIST_RANGE[1] - RAIL_Z), (0, 0)
    )
    mast_damp = pymunk.DampedSpring(
        trolley, mast, (0.0, 1000.0), (0, 0), 0.0, 0.0, DAMPING["hoist"]
    )
    space.add(trolley, mast, rail, rail_damp, mast_joint, mast_damp)
    return trolley, mast


def _add_head(
    space: pymunk.Space, names: Names, mast: pymunk.Body, hook: tuple[float, float]
) -> pymunk.Body:
    """The grapple head (pressure plate and claw crossbar) on the rotator hinge at the hook."""
    hook_x, hook_z = hook
    group = pymunk.ShapeFilter(group=GRAPPLE_GROUP, categories=CAT_OTHER)
    hw, hb, ht = HEAD_PLATE
    bw, bb, bt = HEAD_BAR
    head_verts = [(-hw, hb), (hw, hb), (hw, ht), (-hw, ht)]
    bar_verts = [(-bw, bb), (bw, bb), (bw, bt), (-bw, bt)]
    moment = pymunk.moment_for_box(MASS["head"], (2 * bw, bt - hb))
    head = pymunk.Body(MASS["head"], moment)
    head.position = (hook_x, hook_z)
    plate = pymunk.Poly(head, head_verts, radius=0.01)
    bar = pymunk.Poly(head, bar_verts, radius=0.0)
    for s in (plate, bar):
        s.collision_type = HEAD
        s.friction = FRICTION["head"]
        s.filter = group
        names[s] = "grapple"
    pivot = pymunk.PivotJoint(mast, head, (hook_x, hook_z))
    limit = pymunk.RotaryLimitJoint(mast, head, *ROTATOR_RANGE)
    rot_damp = pymunk.DampedRotarySpring(mast, head, 0.0, 0.0, DAMPING["rotator"])
    space.add(head, plate, bar, pivot, limit, rot_damp)
    return head


def _add_claw_rod(space: pymunk.Space, head: pymunk.Body, hook: tuple[float, float]) -> pymunk.Body:
    """The claw cylinder's rod with a crosshead: slides on the head axis between its stops."""
    hook_x, hook_z = hook
    rod = pymunk.Body(MASS["rod"], MASS["rod"] * (2 * CROSSHEAD_PIN) ** 2 / 12.0)
    rod.position = (hook_x, hook_z + ROD_OPEN_Y)
    rod_joint = pymunk.GrooveJoint(
        head, rod, (0.0, ROD_OPEN_Y), (0.0, ROD_OPEN_Y + CLAW_STROKE), (0, 0)
    )
    rod_damp = pymunk.DampedSpring(head, rod, (0.0, 1000.0), (0, 0), 0.0, 0.0, DAMPING["claw"])
    rod_guide = pymunk.GearJoint(head, rod, 0.0, 1.0)  # the crosshead turns with the head
    space.add(rod, rod_joint, rod_damp, rod_guide)
    return rod


def _add_claws(
    space: pymunk.Space,
    names: Names,
    head: pymunk.Body,
    rod: pymunk.Body,
    hook: tuple[float, float],
) -> tuple[tuple[pymunk.Body, pymunk.Body], tuple[pymunk.Shape, pymunk.Shape]]:
    """Two claws on hinges, each linked to the rod; built in the open position."""
    hook_x, hook_z = hook
    tip_filter = pymunk.ShapeFilter(group=GRAPPLE_GROUP, categories=CAT_OTHER)
    finger_filter = pymunk.ShapeFilter(group=GRAPPLE_GROUP, categories=CAT_OTHER, mask=CAT_OTHER)
    claws: list[pymunk.Body] = []
    tips: list[pymunk.Shape] = []
    for side in (1.0, -1.0):  # right, left
        hinge = (side * CLAW_HINGE[0] + hook_x, CLAW_HINGE[1] + hook_z)
        claw_moment = MASS["claw"] * CLAW_LENGTH**2 / 3.0
        claw = pymunk.Body(MASS["claw"], claw_moment)
        claw.position = hinge
        # right claw closes clockwise (negative pymunk angle), the left one mirrored
        claw.angle = -side * CLAW_OPEN_ANGLE
        finger = pymunk.Segment(claw, (0.0, 0.0), (0.0, -CLAW_LENGTH), 0.04)
        finger.filter = finger_filter  # passes beside logs (out of the plane)
        tip = pymunk.Circle(claw, CLAW_TIP_RADIUS, (0.0, -CLAW_LENGTH))
        tip.filter = tip_filter
        finger.collision_type = FINGER
        tip.collision_type = TIP
        for s in (finger, tip):
            s.friction = FRICTION["tip"]
            names[s] = "grapple"
        # lever pin: inward, horizontal at CLAW_LEVER_MID
        lever_local = _rot((-side * CLAW_LEVER, 0.0), side * CLAW_LEVER_MID)
        hinge_joint = pymunk.PivotJoint(head, claw, hinge)
        link = pymunk.PinJoint(rod, claw, (side * CROSSHEAD_PIN, 0.0), lever_local)
        space.add(claw, finger, tip, hinge_joint, link)
        claws.append(claw)
        tips.append(tip)
    return (claws[0], claws[1]), (tips[0], tips[1])


def add_logs(
    space: pymunk.Space, names: Names, sc: LoaderScenario, rng: np.random.Generator
) -> LoaderLogs:
    """The scenario's logs, stacked on the skids of its start store (drawn from ``rng``)."""
    c = STORE_CENTER[sc.start]
    log_filter = pymunk.ShapeFilter(categories=CAT_LOG)
    bodies: list[pymunk.Body] = []
    lengths: list[float] = []
    radii: list[float] = []
    z = SKID_TOP
    for i in range(sc.n_logs):
        length = float(rng.uniform(*sc.log_length))
        r = float(rng.uniform(*sc.log_radius))
        x = c + float(rng.uniform(-sc.jitter, sc.jitter))
        # a cylinder of radius r seen from the side; mass and inertia of the cylinder
        mass = LOG_DENSITY * math.pi * r * r * length
        moment = mass * (length * length / 12.0 + r * r / 4.0)
        body = pymunk.Body(mass, moment)
        body.position = (x, z + r + 0.002)
        shape = pymunk.Poly(body, _box(0.0, 0.0, 0.5 * length - 0.02, r - 0.02), radius=0.02)
        shape.collision_type = LOG
        shape.friction = FRICTION["log"]
        shape.filter = log_filter
        names[shape] = f"log{i}"
        space.add(body, shape)
        bodies.append(body)
        lengths.append(length)
        radii.append(r)
        z += 2 * r + 0.002
    return LoaderLogs(bodies=tuple(bodies), lengths=tuple(lengths), radii=tuple(radii))


def _rot(v: tuple[float, float], angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _box(cx: float, cy: float, hx: float, hy: float) -> list[tuple[float, float]]:
    return [(cx - hx, cy - hy), (cx + hx, cy - hy), (cx + hx, cy + hy), (cx - hx, cy + hy)]
