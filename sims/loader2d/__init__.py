"""`loader2d-v1`: the 2D loading crane of thesis §7.1 (fig. 7.1) in pymunk.

A gantry moves logs from one log store to another. Seen from the side, in the world
x–z plane (pymunk's y is world z, world y = 0):

    rail (static) ══ trolley ═════════════════════════  z = RAIL_Z
                       ║ hoist mast (prismatic, vertical)
                       ● hook = tip, rotator hinge
                     ┌─┴─┐ grapple head, two claws on hinges, one claw cylinder
                    /     \\
     |  ▄▄▄▄▄▄▄▄  |           |              |
     |  ▀▀▀▀▀▀▀▀  |           |              |       poles bound each store,
     |_▄_______▄__|___________|______________|       logs lie on two skids
        store_a                    store_b

Joints (spec order), each with an extension/angle sensor and a speed sensor (§5.2.4):

* ``trolley`` prismatic, q = world x of the hook (tip), driven by a linear motor (eq. 5.6)
  pushing the trolley against the rail;
* ``hoist`` prismatic, q = world z of the hook, linear motor between mast and trolley;
* ``rotator`` hinge between hook and grapple head, q = head angle counter-clockwise in
  the usual x-right/z-up picture (a rotation about world −y), hinge motor (eq. 5.5);
* ``claw`` prismatic claw cylinder in the head, q = its stroke from the closed stop
  (positive = open), linear motor between cylinder rod and head. Two links turn the rod
  into the two claws' rotation about their hinges, as in a real grapple (§7.1).

So ``Observation.tip == (q_trolley, 0, q_hoist)`` exactly (GantryKinematics relies on it).

Grasping is contact and friction only. A real grapple's claws pass in front of and
behind a log (out of the plane) and meet under it; in 2D the claw fingers therefore do
not touch logs, and the claw tips (pads) take a contact with a log only when they first
meet it from below or above (the contact normal in the head frame is mostly vertical).
A tip that first meets a log edge-on is passing beside it and ignores it until they
separate. The log is held between the two tips below and the head plate above; if it is
gripped far from its centre of mass, its weight overcomes the claw force and it tilts.

Joint damping (rail and mast friction, the rotator's leakage, the claw cylinder's flow
resistance) is a pymunk damped spring of zero stiffness on each joint, which pymunk
applies implicitly (stable at any rate) and at no Python cost per substep.

Modules: `dimensions` (geometry, masses and the spec), `scenario`, `build` (the pymunk
world), `system` (`Loader2D`).
"""

from sims.loader2d.dimensions import LOG_DENSITY, NAME, SKID_TOP, STORE_CENTER, make_spec
from sims.loader2d.scenario import LoaderScenario
from sims.loader2d.system import Loader2D

__all__ = [
    "LOG_DENSITY",
    "NAME",
    "SKID_TOP",
    "STORE_CENTER",
    "Loader2D",
    "LoaderScenario",
    "make_spec",
]
