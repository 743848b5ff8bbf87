"""`autonomous` — supervisory control (thesis §2.2.3): the automation alone.

The automation tracks the planned path of each transport leg (follow-the-carrot,
algorithm 3 without an operator term) at the speed the task times it to — the joints'
speed, acceleration and jerk limits read off their actuators, jerk-limited so the
grapple's swing is not excited (`atvs_study.control.timing`), with ``speed`` and
``accel`` as caps on the tip's own —, turns the rotator, and — unlike every other
mode — also closes and opens the claws, so it runs the whole cycle. The operator's
sticks are ignored; the operator can only ``start``, ``interrupt`` and resume with
``start`` (handled by `SharedControl`). Interrupted or idle, every reference is zero:
the machine holds still.

``cycle_version`` (every automated mode; issue 24, "automation worth comparing
against") is 11 by default. Version 2: a leg lifts off vertically only with a log held or the open
claws within the planner's approach height of what lies below them — the first leg of a
trial starts with the grapple hanging in the air, and its vertical half metre was a
corner the jerk-limited timing stopped for (0.66 s of the forwarder's cycle) — and the
automated grab lifts once the claws have been shut and still for 0.1 s, not 0.3 s (a
grab that missed is still caught by the lift check), and the end of a timed leg: it
has arrived once the tip stands still on its end point, and on the final approach the
tracker drives the tip no faster than the approach's linear loop. (The generator,
re-started every period from the tip's progress, can find too little room left to
stop in; its speed then took a second to come down while it drove the tip back and
forth across the end point, which set the grapple swinging: the forwarder's residual
swing at the release went from 1.5° to 0.2°.) Version 3 also commands
the timed speed the TIP joints' actuator lag ahead (`atvs_study.control.timing.
actuator_lag`: a hydraulic drive's dead time + spool lag, 0.12–0.16 s on the pilot's
forwarder; none on the direct motors, where version 3 runs as 2): without it the tip
ran 0.15–0.17 s behind the timed profile, 0.2–0.3 m at speed. Version 4 also keeps
the timing to its speed caps where the path slows
(`PathTiming.end_aware`): the generator's room to brake for a slower stretch left out
the acceleration under way, and it went through the forwarder's slow corners at up to
1.6× their cap and the loader's hoist-limited middle at 1.5× (a speed limit); and a
slow stretch just before the end is passed already braking as the stop after it needs,
instead of reached at zero acceleration too fast to stop and crept out of (the
forwarder's first leg: 2 s). Version 5 also bridges the valleys of a
smooth move's height profile (`atvs_study.control.planner.bridged`): the lowest
profile ran the forwarder's first leg 0.7 m down toward the cab and 0.5 m up again over
the engine, two bends the timing slowed for; held at height, that leg takes 12.1 s
instead of 15.2 s and the pilot's cycle 27.9 s instead of 31.9 s (the loader's moves,
lifts out of one store and into the other, have no valley and run as before). Version
6 plans the held log as what it is instead of the disc of half its
length (where the automation turns it: not in guidance, whose operator works the
rotator, `registry.Entry.turns_load`): its axis at the yaw the rotator turns it to
along the path (`Carried.half_length`, `Plan.yaw`), turned in proportion to the
horizontal distance covered, and the rotator follows that yaw (the planned rate fed
forward, less the slew's: without
it the log trailed the plan by 17°). It is set down with its ends the clearance, its
radius and a swing of ``swing_tol`` from the front gate, where the simulated operator
sets it down too (`atvs_study.tasks.placement.place_spot`): with the place's end margin
alone the hydraulic drive's 4–5° swing while lowering brought the log to 0.12 m of the
gate, inside the 0.15 m clearance (version 5: 0.147 m). The forwarder's to_place leg
takes 11.8 s instead of 13.0 s on the pilot's hydraulic drive. The loader's log, in its
plane, has no yaw to plan (its rotator tilts it in the plane): it runs as 5. Version 7
also damps the grapple's swing while the held log is lowered into place: the tip follows
the grapple's offset at the swing's angular frequency (`WorkCycle._swing_damping`). The
swing left at the release is the one the corner into the descent sets going, 2.7 s
before it (the tip's horizontal braking ends within a fraction of a swing period); left
to itself the release caught it at whatever phase the stop came to (direct motors,
version 6: 1.58° at the release, 2.0° over its last second; version 7: 0.26° and 0.39°;
hydraulic: 0.60° and 3.3° against 1.81° and 1.94°: there the grapple leans, the log
gripped 5.8 cm off its middle; the damping, which acts on the offset from plumb, chases
the lean and holds the tip 3.4 cm short of the place point). Version 8: grabbing by
itself, the automation fetches a log with no other log within the open grapple's reach
of its middle before a crowded one (`WorkCycle._choose_log`; demo S04 trial 18: eleven
grabs on a log with a neighbour's end 0.52 m beside its middle, 87.8 s; re-simulated
with 8, 31.3 s); the bench's cycles are 7's. Version 9 (0.02-0.03 s slower)
damps the swing about the angle the load rests at, estimated from the grapple's own
motion (`WorkCycle._track_grapple`): the lean is ≈ 2.5 cm (1.1°), and the grapple 4.4 cm
off plumb at 7's release was swinging back from past it, not holding still; with 9 the
hydraulic tip ends 0.7 cm from the place point and the release catches 1.21° (7: 1.81°),
direct motors 0.22° (0.26°). The log's middle is set down by the grip, which the aim does
not count: 3.3 cm toward the gate with 9 (1.7 cm away from it with 7, by the chase).
Version 10 times every leg so that a change of speed takes
one swing period (`atvs_study.control.timing.time_path`'s ``one_period``: the
acceleration limit the leg's top speed over the period, the joints' own jerk) instead of
ramping the acceleration over one: a start or stop at 1.5 m/s then takes 2.4 s instead
of 4.1 s and leaves the grapple as still; and it plans a held log inside the closed claws, not under
them (`WorkCycle._held_depth`: 0.09 m less to climb over the stakes). The pilot's
hydraulic forwarder: 23.4 s against a bound of 19.8 s (1.18x; 9: 26.6 s), swing at the
release 0.33 deg; direct motors 24.3 s (1.24x), but 0.71 deg at the release against 8's
0.26 deg — the descent is shorter, and the damping, fighting the tracker that holds the
tip on the path's end, leaves the grapple 2 cm off; the loader 18.8 s (8: 20.4 s). On the
forwarder it is the default since stop 33 (as 11): the pilots' forwarder runs the
hydraulic drive, where 10 is faster and leaves less swing than 8 (the direct motors'
0.71 deg is half of version 1's). Of the two co-driven forwarder trials of 144 that
timed out with it in stop 32's seeded
demo (none with 8), the trajectory one was the simulated operator's collision watch
extrapolating the log, pitched 13-19 deg in the grip after 10's quicker speed changes,
through the bunk onto the frame beneath it (fixed in the operator model), the blending
one blending's open-loop drift inside the arc onto the gate, which struck it with 8 as
well (taken back from `blend_version` 3, `atvs_study.modes.blending`).
Version 11 (the default since stop 33) is 10 where the grapple hangs free to swing
(the forwarder: the same cycle), and where a powered joint holds it
(`sims.base.GrappleAxes.hangs_free`: the loader's head, hinged on its rotator,
0.15-0.2 deg off plumb over the pilot's cycle) it times the legs with no swing period to
shape for (10 held the loader's acceleration to 0.75 m/s², its 1 m/s top speed over the
1.33 s period of the 0.44 m
hang) and plans the held log pitched by the rotator's tolerance instead of the free
grip's ``pitch_tol`` (measured: the rotator keeps it within 0.004 rad of level), 0.045 m
less to climb over the poles and come down again: the loader's pilot cycle 18.62 s
against 18.84 (bound 11.72). What is left of the loader's gap is the scene's: over the
poles between the stores the level log must climb about 1.9 m at the hoist's 0.6 m/s
and come down again, and no collision-free move under the same limits and clearance
takes less than 16.9 s (1.44x the obstacle-free bound; notes of issue 24).
Version 1 is the cycle
before issue 24; trials recorded without the parameter re-simulate as version 1
(`ParamSpec.recorded`), trials recorded with it as the version they name.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from atvs_study.modes.base import AUTOMATION, TRACKING, Automation, Blend, CraneJoints, tracker
from atvs_study.modes.params import ModeSpec, ParamValue
from atvs_study.modes.stick_layout import OperatorRef
from sims.base import Observation

SPEC = ModeSpec(
    name="autonomous",
    summary="supervisory control (§2.2.3): automation alone, operator starts/interrupts",
    params=AUTOMATION + TRACKING,
)


class Autonomous:
    def __init__(self, machine: CraneJoints, params: Mapping[str, ParamValue]) -> None:
        self.machine = machine
        self.params = params

    def arbitrate(self, op: OperatorRef, obs: Observation, auto: Automation) -> Blend:
        m = self.machine
        qd = auto.extra.copy()
        closest = carrot = None
        if auto.running and auto.leg is not None:
            c = tracker(m, auto.leg, obs, self.params)
            qd += m.ik(obs, c.velocity)
            closest, carrot = c.closest, c.carrot
        qd = m.limit(qd)
        return Blend(
            qd_ref=qd,
            operator_ref=np.zeros(m.n),
            automation_ref=qd,
            authority=0.0,
            closest=closest,
            carrot=carrot,
        )
