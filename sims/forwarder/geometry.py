"""Dimensions, limits, masses and speeds of the Valmet 830-class forwarder: the one source.

Both the MuJoCo model (`sims.forwarder.model`) and the analytic crane kinematics
(`atvs_study.control.kinematics`) read this dataclass, so the model and the IK cannot
drift apart. Crane symbols follow thesis fig. 4.4 (see DESIGN.md for the errata):

    L1  height of the boom pivot above the foot of the slewing axis (``crane_base``)
    L2  main boom length, pivot to arm pivot, along the boom's x
    D1  offset of the arm pivot perpendicular to the main boom (up at θ2 = 0)
    L3  outer boom length, arm pivot to the telescope tip at d = 0, along the arm's x
    D2  offset of the telescope axis perpendicular to the outer boom (up at θ2+θ3 = 0)

Values are class estimates for an eight-wheel forwarder with a ~70 kNm crane; which
ones are estimates and which come from public data is in
``sims/models/forwarder830/README.md``. Frames: the machine's x points forward, z up;
``crane_base`` sits on the rear frame and carries the fig. 4.4 frame with x forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class ForwarderGeometry:
    # --- crane, thesis fig. 4.4 (m) -------------------------------------------------
    L1: float = 2.2
    L2: float = 4.2
    L3: float = 3.0
    D1: float = 0.3
    D2: float = 0.2
    # --- crane joint limits (rad, m) --------------------------------------------------
    slew_range: tuple[float, float] = (-math.radians(190.0), math.radians(190.0))
    boom_range: tuple[float, float] = (-0.35, 1.35)
    arm_range: tuple[float, float] = (-2.7, 0.25)
    telescope_range: tuple[float, float] = (0.0, 2.0)
    # Negative claw angles let the closed claws cross under a thin log, so they squeeze
    # any log diameter instead of stopping at a fixed closed shape.
    claw_range: tuple[float, float] = (-0.45, 1.3)
    steer_range: tuple[float, float] = (-0.7, 0.7)
    swing_range: tuple[float, float] = (-2.4, 2.4)  # along the boom plane
    sway_range: tuple[float, float] = (-1.0, 1.0)  # across it
    # --- nominal joint speeds (full stick) ---------------------------------------------
    slew_speed: float = 0.76
    boom_speed: float = 0.3
    arm_speed: float = 0.3
    telescope_speed: float = 0.5
    rotator_speed: float = 2.0
    claw_speed: float = 0.8
    steer_speed: float = 0.4
    wheel_speed: float = 4.0  # rad/s ≈ 2.6 m/s on a 0.65 m tyre, off-road speed
    # --- crane masses (kg) -------------------------------------------------------------
    column_mass: float = 500.0
    boom_mass: float = 400.0
    arm_mass: float = 280.0
    telescope_mass: float = 110.0
    link_mass: float = 15.0
    rotator_mass: float = 55.0
    grapple_mass: float = 150.0
    claw_mass: float = 25.0  # each of two
    # --- grapple (m) ------------------------------------------------------------------
    link_length: float = 0.4  # first (swing) hinge to second (swing) hinge
    rotator_length: float = 0.35  # second hinge to the rotator's turning face
    claw_pivot_y: float = 0.10  # claw pivots, either side of the grapple's x axis
    claw_pivot_z: float = -0.27  # below the rotator face
    claw_arc_radius: float = 0.3
    claw_thickness: float = 0.045
    claw_half_width: float = 0.2  # along the log
    # --- passive grapple hinges (thesis §7.2.2: dampers, no actuation) -----------------
    swing_damping: float = 120.0  # N·m·s/rad
    swing_friction: float = 15.0  # N·m
    # --- joint losses (hydraulic flow losses, drivetrain): viscous, N·m·s/rad or N·s/m ---
    # The damping keeps speeds bounded even with the motor's speed term gone (eq. 5.5
    # gives no torque far from ω_opt), e.g. a boom falling under gravity.
    slew_damping: float = 8.0e3
    boom_damping: float = 6.0e4
    arm_damping: float = 6.0e4
    telescope_damping: float = 4.0e4
    rotator_damping: float = 3000.0
    claw_damping: float = 6000.0
    steer_damping: float = 3.0e4
    wheel_damping: float = 500.0
    bogie_damping: float = 3.0e3
    # --- peak motor efforts (N·m, N) ----------------------------------------------------
    # Boom: ~70 kNm static load at full reach with a log, plus the damping at speed.
    slew_torque: float = 6.0e4
    boom_torque: float = 1.5e5
    arm_torque: float = 1.2e5
    telescope_force: float = 4.5e4
    rotator_torque: float = 9.0e3
    claw_torque: float = 7.0e3
    steer_torque: float = 1.6e5
    wheel_torque: float = 8.0e3
    # --- machine (m, kg) ----------------------------------------------------------------
    wheel_radius: float = 0.65
    wheel_width: float = 0.6
    wheel_mass: float = 250.0
    track: float = 2.1  # wheel centre to wheel centre across
    bogie_spacing: float = 1.5  # axle to axle within a bogie
    bogie_mass: float = 300.0
    rear_bogie_x: float = -2.9  # from the slewing axis, along the machine
    articulation_x: float = 0.9  # steering joint, from the slewing axis
    front_bogie_x: float = 2.0  # from the steering joint
    crane_base_z: float = 1.0  # slewing axis foot above the axles
    rear_frame_mass: float = 3200.0
    front_frame_mass: float = 4200.0  # engine, cab, transmission
    # Load space: two bunks with a pair of stakes each, the front gate, and a bolster (a
    # bunk without stakes) between them: with the bunks alone, 2.7 m apart, a 3 m log put
    # down a little off-centre or turned fell between them; stakes in the middle would
    # leave the open grapple 0.33 m to either side where the logs are set down.
    bunk_x: tuple[float, float] = (-1.9, -4.6)
    bolster_x: tuple[float, ...] = (-3.25,)
    bunk_top_z: float = 0.8  # above the axles
    bunk_half_width: float = 1.25
    stake_height: float = 1.7
    gate_x: float = -1.05
    gate_height: float = 1.9
    # Smallest radius around the slewing axis an automated move swings the tip at: folded
    # at its limits the crane reaches in to about 1.7 m at carrying height (boom 1.32,
    # arm −2.64 rad in a dry run), and the IK crawls near those limits.
    swing_radius: float = 2.5
    # --- logs --------------------------------------------------------------------------
    log_density: float = 900.0  # kg/m³, fresh conifer

    @property
    def tip_ranges(self) -> tuple[tuple[float, float], ...]:
        """Limits of the four TIP joints θ1, θ2, θ3, d in that order."""
        return (self.slew_range, self.boom_range, self.arm_range, self.telescope_range)

    @property
    def gross_reach(self) -> float:
        """Horizontal reach from the slewing axis with the booms straight and level."""
        return self.L2 + self.L3 + self.telescope_range[1]

    @property
    def crane_base_pos(self) -> tuple[float, float, float]:
        """``crane_base`` in the rear frame (whose origin is under the slewing axis)."""
        return (0.0, 0.0, self.crane_base_z)


DEFAULT_GEOMETRY = ForwarderGeometry()
