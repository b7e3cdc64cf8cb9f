"""The valve's physics: the T-bar handle turning about its stem, and the two jaws of the gripper
in contact with it, in the plane of the panel seen along the stem, on pymunk (Chipmunk2D).

The plane's coordinates are the valve frame's at handle angle 0 (V0, :mod:`models.lib.valve_task`):
X along V0's y (to the right, seen from the vehicle), Y along V0's z (down); an angle in the
plane is a rotation about V0's x axis (into the panel), so the handle's angle in the plane is
the handle angle of the panel unit, and positive turns are clockwise seen from the vehicle.
Gravity does not act in the plane (the stem carries the handle's weight); the force along the
stem is not modelled (the jaws leave the plane instead, :mod:`models.valve`).

- The handle: a bar (a capsule of the bar's length and radius) on a body pinned at its centre
  to the panel, with its moment of inertia; the valve's friction acts on it as a Chipmunk
  motor held at rate 0 whose largest torque is the breakaway torque while the handle is at rest
  (below ``stick_rate``) and the Coulomb torque while it turns: it holds any torque below the
  breakaway, and opposes a turn with the Coulomb torque; the end stops are a rotary limit
  joint at the start angle and a quarter turn from it in the valve's direction.
- The jaws: two dynamic bodies (flat fingers, boxes of the jaw's length and thickness,
  parallel to the gripper's y axis, on either side of the grasp point along its z axis), each
  pulled toward its place on the palm (the gripper's centre, a body of its own pulled by the
  arm's compliance to where the arm's kinematics put the grasp point) by a linear
  spring-damper, and toward the gripper's angle by a torsional one, each with a largest force
  (torque), evaluated by this module once per substep and applied as a force: the contact
  forces are what these springs push with. The place of each jaw follows the palm and the
  jaws' half-gap, a function of the arm's jaw opening through three points (closed: the bar's
  radius less the squeeze of ``grip_force``; ``jaw_grip_angle``: the bar's radius, where they
  touch it; fully open: ``jaw_half_opening``).
- A jaw's contact force is its momentum balance over each substep (its springs and the bar
  are the only forces on it); the torque on the handle, the moments of those impulses about
  the stem. What the springs push with, the gripper feels back: the reaction on the gripper is
  minus the palm's spring force and the jaws' torsion and spring moments, averaged over the
  step.

Chipmunk steps at a fixed substep; the same inputs give the same outputs, bit for bit (one
space per reset, no randomness, no wall-clock).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from . import params as _params
from .valve_task import Jaws
from .valve_task import half_gap as valve_task_half_gap

_p = _params.sourced
# the properties' setters, called directly: pymunk's own __setattr__ (a check of the name on
# every assignment) was a fifth of the step
_SET_FORCE = pymunk.Body.force.fset
_SET_TORQUE = pymunk.Body.torque.fset
_SET_MAX_FORCE = pymunk.Constraint.max_force.fset
COLLISION_SLOP = 1e-4  # m: the overlap Chipmunk leaves uncorrected
# the overlap left after a second: Chipmunk's default (0.0018) pushes overlapping shapes apart
# too slowly for jaws closing on a bar at a few cm/s (2 mm stayed overlapped; tests)
COLLISION_BIAS = 1e-9
CONTACT_FORCE = 0.1  # N: a jaw touches the bar when it pushes it harder than this
_SIDES = (1.0, -1.0)  # the jaws' sides of the grasp point along the gripper's z axis

ROLL_BAND = "chosen: a few N m, because the reaction about the stem rolls the vehicle, and " \
    "roll is held only by the restoring moment W BG (about 385 N m/rad): 1.5 N m rolls it 0.2 deg"


@dataclass(frozen=True)
class Valve(_params.Sourced):
    """The valve (handle, friction, end stops) and the jaws' contact model."""

    inertia: float = _p(1.0e-3, "kg.m2", "the handle with the valve's stem and ball about the "
                        "stem", "chosen: a 0.1 m steel T-bar alone is 8e-5 kg m2 (0.1 kg, L^2 / "
                        "12); the ball and stem of a 1-inch quarter-turn valve bring it to "
                        "about 1e-3",
                        min=_params.POSITIVE)
    breakaway_torque: float = _p(1.5, "N.m", "the torque the valve holds at rest", ROLL_BAND,
                                 min=0.0)
    coulomb_torque: float = _p(1.0, "N.m", "the friction torque while it turns",
                               ROLL_BAND + "; two thirds of the breakaway", min=0.0)
    stick_rate: float = _p(1.0e-3, "rad/s", "below this rate the valve is at rest (the "
                           "breakaway torque holds it)", "chosen", min=0.0)
    travel: float = _p(math.pi / 2, "rad", "the end stops' span: a quarter turn from the "
                       "start angle", "PANDORA's task: a quarter-turn valve", min=0.0)
    direction: float = _p(1.0, "1", "the way it turns from its start angle: +1 clockwise "
                          "seen from the vehicle (about the valve frame's x axis), -1 the "
                          "other way", "chosen: clockwise closes (right-hand thread)",
                          min=-1.0, max=1.0)
    end_stops: float = _p(1.0, "1", "1: the end stops are in place; 0: removed (physics "
                          "checks)", "chosen", min=0.0, max=1.0)
    jaw_length: float = _p(0.04, "m", "a jaw's length along the bar (the finger's width)",
                           "chosen: the ARM5E's fingers are about 4 cm wide",
                           min=_params.POSITIVE)
    jaw_thickness: float = _p(0.006, "m", "a jaw's thickness across the bar", "chosen",
                              min=_params.POSITIVE)
    jaw_mass: float = _p(0.2, "kg", "each jaw's mass (the finger with its share of the "
                         "gripper)", "chosen", min=_params.POSITIVE)
    jaw_moment: float = _p(1.0e-4, "kg.m2", "each jaw's moment of inertia about its centre",
                           "chosen: a 0.2 kg finger of 4 cm, with the wrist's share",
                           min=_params.POSITIVE)
    arm_stiffness: float = _p(3.0e3, "N/m", "the arm's compliance at the grasp point, in the "
                              "plane: the spring pulling the gripper's centre (the palm) to "
                              "where the arm's kinematics put it", "chosen: a light 1 m arm "
                              "of a few kN/m; a 7 mm offset of the bar in the closing jaws "
                              "pushes with 21 N", min=_params.POSITIVE)
    palm_mass: float = _p(0.5, "kg", "the gripper's centre's mass", "chosen",
                          min=_params.POSITIVE)
    jaw_stiffness: float = _p(2.0e4, "N/m", "the linear spring pulling a jaw to its place on "
                              "the palm (the finger's drive)",
                              "chosen: 2.5 mm at 50 N", min=_params.POSITIVE)
    jaw_torsion: float = _p(30.0, "N.m/rad", "the torsional spring turning a jaw to the "
                            "gripper's angle (the wrist's and fingers' compliance)",
                            "chosen: the torsion alone winds up 1.4 deg at the breakaway "
                            "(two jaws); with the springs' give at the contact about 3.5 deg",
                            min=_params.POSITIVE)
    jaw_damping_ratio: float = _p(0.7, "1", "damping ratio of both springs", "chosen",
                                  min=0.0)
    jaw_max_force: float = _p(150.0, "N", "the largest force of the palm's and each jaw's "
                              "linear spring (the arm's and the gripper's)", "chosen: above "
                              "1.5 times the controller's safety limit (80 N), so that the "
                              "watch, not this cap, keeps the contact force down",
                              min=_params.POSITIVE)
    jaw_max_torque: float = _p(2.5, "N.m", "the largest torque of a jaw's torsional spring "
                               "(the wrist's share)", "chosen: two jaws turn 5 N m, three "
                               "times the breakaway", min=_params.POSITIVE)
    wrist_max_torque: float = _p(1.0e6, "N.m", "the largest torque the wrist's drive turns "
                                 "the jaws with: beyond it the wrist gives way (the gripper "
                                 "slips back from the arm's roll)", "chosen: none in the ideal "
                                 "world (the realistic world's 8 N m, estimated)",
                                 min=_params.POSITIVE)
    grip_force: float = _p(20.0, "N", "the closed jaws' squeeze on the bar", "chosen",
                           min=0.0)
    friction: float = _p(0.5, "1", "friction coefficient between the jaws and the bar",
                         "chosen: steel on steel, dry", min=0.0)
    substep: float = _p(1.0e-3, "s", "the fixed substep of Chipmunk inside the unit's step",
                        "chosen: 1 kHz inside the unit's 100 Hz; the jaws' springs have "
                        "omega dt <= 0.55", min=_params.POSITIVE)

    def check(self) -> None:
        bad = []
        if self.direction not in (-1.0, 1.0):
            bad.append("direction must be +1 or -1")
        if self.coulomb_torque > self.breakaway_torque:
            bad.append("coulomb_torque must not exceed breakaway_torque")
        if bad:
            raise ValueError("valve: " + "; ".join(bad))


def half_gap(valve: Valve, jaws: Jaws, opening: float) -> float:
    """The jaws' half-gap (m) at the arm's jaw ``opening`` (rad), closed on the bar less the
    squeeze ``grip_force / jaw_stiffness`` (:func:`models.lib.valve_task.half_gap`)."""
    return valve_task_half_gap(jaws, opening, valve.grip_force / valve.jaw_stiffness)


class ValvePhysics:
    """The pymunk space of one valve and the gripper's jaws. :meth:`step` advances it by a unit
    step, given the gripper's pose in the plane at the step's end; its outputs are averages
    over the step's substeps."""

    def __init__(self, valve: Valve, jaws: Jaws, angle0: float):
        self.v, self.jaws, self.angle0 = valve, jaws, float(angle0)
        v = valve
        self.space = space = pymunk.Space()
        space.iterations = 20
        space.damping = 1.0
        # Chipmunk's default slop (0.1) is in its users' pixels: here it would be 10 cm of
        # penetration left uncorrected
        space.collision_slop = COLLISION_SLOP
        space.collision_bias = COLLISION_BIAS
        self.bar = bar = pymunk.Body(1.0, v.inertia)
        bar.position = (0.0, 0.0)
        bar.angle = self.angle0
        half = jaws.bar_length / 2
        self.bar_shape = pymunk.Segment(bar, (-half, 0.0), (half, 0.0), jaws.bar_radius)
        self.bar_shape.friction = v.friction
        self.bar_shape.elasticity = 0.0
        pin = pymunk.PivotJoint(space.static_body, bar, (0.0, 0.0), (0.0, 0.0))
        space.add(bar, self.bar_shape, pin)
        self.motor = None
        if v.breakaway_torque > 0:
            self.motor = pymunk.SimpleMotor(space.static_body, bar, 0.0)
            self.motor.max_force = v.breakaway_torque
            self.stuck = True
            space.add(self.motor)
        if v.end_stops >= 0.5:
            a, b = sorted((self.angle0, self.angle0 + v.direction * v.travel))
            space.add(pymunk.RotaryLimitJoint(space.static_body, bar, a, b))
        self.jaw_bodies, self.jaw_shapes = [], []
        for _ in range(2):
            body = pymunk.Body(v.jaw_mass, v.jaw_moment)
            # a box: Chipmunk's capsule-on-capsule contact left nearly parallel jaws 2 mm
            # inside the bar (tests)
            shape = pymunk.Poly.create_box(body, (v.jaw_length, v.jaw_thickness))
            shape.friction = v.friction
            shape.elasticity = 0.0
            shape.sensor = True
            space.add(body, shape)
            self.jaw_bodies.append(body)
            self.jaw_shapes.append(shape)
        self.palm = pymunk.Body(v.palm_mass, 1.0)  # no shape: it touches nothing
        space.add(self.palm)
        self.c_arm = 2 * v.jaw_damping_ratio * math.sqrt(v.arm_stiffness * v.palm_mass)
        self.last = None  # the gripper's point and angle at the last step
        self.c_lin = 2 * v.jaw_damping_ratio * math.sqrt(v.jaw_stiffness * v.jaw_mass)
        self.c_rot = 2 * v.jaw_damping_ratio * math.sqrt(v.jaw_torsion * v.jaw_moment)
        # the springs' constants (:meth:`_jaw_springs`): the jaws' stiffness, torsion and
        # their damping, the arm's stiffness and damping, the largest force and torque
        self.springs = (v.jaw_stiffness, v.jaw_torsion, self.c_lin, self.c_rot,
                        v.arm_stiffness, self.c_arm, v.jaw_max_force, v.jaw_max_torque)
        self.solid = False
        self.angle = self.angle0
        self.rate = 0.0
        # the wrist's give: how far the jaws lag the arm's roll where the drive is at its
        # limit; the stiffness of the jaws' turn about the palm, for the give's size
        self.slip = 0.0
        self.k_turn = 2.0 * (v.jaw_torsion + v.jaw_stiffness * jaws.bar_radius ** 2)

    def _places(self, p, phi, gap):
        """Each jaw's place (x, y, angle) for the gripper at p (2,) turned phi, half-gap gap."""
        off = gap + self.v.jaw_thickness / 2
        nx, ny = -math.sin(phi), math.cos(phi)  # the gripper's z axis in the plane
        return [(p[0] + s * off * nx, p[1] + s * off * ny, phi) for s in (1.0, -1.0)]

    def _overlaps(self) -> bool:
        """Whether a jaw, where it was just placed, overlaps the bar (capsule on capsule)."""
        bar = [self.bar.local_to_world(q) for q in (self.bar_shape.a, self.bar_shape.b)]
        reach = self.bar_shape.radius + self.v.jaw_thickness / 2
        for s in self.jaw_shapes:
            hl = self.v.jaw_length / 2  # the box as the capsule around its mid-line
            jaw = [s.body.local_to_world(q) for q in ((-hl, 0.0), (hl, 0.0))]
            if _segment_distance(*bar, *jaw) < reach:
                return True
        return False

    def step(self, dt: float, p, phi: float, gap: float, in_plane: bool) -> dict:
        """Advance by dt (a whole number of substeps), the gripper's place ramped from the
        last call's to p = (x, y) (m, in the plane) turned phi (rad, the angle of its y axis in
        the plane) over the step,
        the jaws' half-gap ``gap`` (m), and the jaws in the bar's plane or not. Returns the
        averages over the step of: the reaction force (2,) and torque on the gripper, each
        jaw's contact force on the bar (N), the jaws' torque on the bar about the stem, and
        whether both jaws pushed on the bar within the step (a stick-slip jump of the handle
        can leave one jaw off it for a substep or two).

        Each step: whether the jaws take part in the contact (:meth:`_in_contact`); if they
        do, each substep the jaws' and the palm's springs (:meth:`_jaw_springs`), the space's
        substep, and the jaws' load on the handle (:meth:`_handle_load`)."""
        n, h = self._split(dt)
        p = (float(p[0]), float(p[1]))
        p0, phi0 = self.last if self.last is not None else (p, phi)
        self.last = (p, phi)
        if not self._in_contact(self._places(p, phi, gap), p, p0, phi - phi0, dt, in_plane):
            return self._free_step(n, h)
        fx = fy = torque = 0.0
        contact, last = [0.0, 0.0], [0.0, 0.0]
        on_bar = 0.0
        off = gap + self.v.jaw_thickness / 2
        vpx, vpy = (p[0] - p0[0]) / dt, (p[1] - p0[1]) / dt
        dphi = _wrap(phi - phi0)
        omega = dphi / dt
        for i in range(n):
            w = (i + 1) / n
            tx, ty = p0[0] + w * (p[0] - p0[0]), p0[1] + w * (p[1] - p0[1])
            ta = phi0 + w * dphi - self.slip
            fpx, fpy, (m0, m1, mp), before = self._jaw_springs(tx, ty, ta, vpx, vpy, omega,
                                                               off, p)
            over = abs(m0 + m1) - self.v.wrist_max_torque
            if over > 0:  # the drive at its limit: the wrist gives way by what is over
                self.slip += math.copysign(over / self.k_turn, m0 + m1)
            fx -= fpx
            fy -= fpy
            torque = torque - m0 - m1 - mp  # the wrist's reaction: minus the jaws', the palm's
            self._friction()
            self.space.step(h)
            for j, (c, moment) in enumerate(self._handle_load(before, h)):
                contact[j] += c
                last[j] = max(last[j], c)
                on_bar -= moment  # the bar gets minus the moment of the jaw's contact impulse
        self.angle, self.rate = self.bar.angle, self.bar.angular_velocity
        both = all(c > CONTACT_FORCE for c in last)  # each jaw pushed the bar in the step
        return {"force": (fx / n, fy / n), "torque": torque / n,
                "contact": (contact[0] / n, contact[1] / n), "bar_torque": on_bar / n,
                "both": both}

    def _in_contact(self, places, p, p0, dphi, dt, in_plane: bool) -> bool:
        """Whether the jaws take part in the contact this step (``solid``): jaws out of the
        bar's plane leave it; jaws in the plane enter it once, placed at their ``places``,
        they clear the bar (jaws entering the plane on the bar stay off it). Jaws not in the
        contact follow the gripper: placed at p and their places, moving as the gripper moved
        since the last step (from p0, turned by dphi, in dt)."""
        if not in_plane:  # the jaws off the bar's plane: they follow the gripper, no contact
            if self.solid:
                for s in self.jaw_shapes:
                    s.sensor = True
                self.solid = False
        elif not self.solid:
            self._place_jaws(places, p, p0, dphi, dt)
            if not self._overlaps():  # they enter the plane clear of the bar
                for s in self.jaw_shapes:
                    s.sensor = False
                self.solid = True
        if not self.solid:
            self._place_jaws(places, p, p0, dphi, dt)
        return self.solid

    def _jaw_springs(self, tx, ty, ta, vpx, vpy, omega, off, p):
        """The springs of one substep, applied to the bodies as forces: the palm (the
        gripper's centre) pulled by the arm's compliance toward the gripper's point (tx, ty)
        moving at (vpx, vpy) (m, m/s); each jaw by its linear spring toward its place, ``off``
        (m) from the palm along the gripper's z axis at the gripper's angle ta (rad), moving
        with the palm, and by its torsional spring toward ta turning at omega (rad/s); each
        force (torque) capped at its largest. Returns the palm's spring force (N, N); the
        moments (N m) the wrist feels, negated: each jaw's torsion with its spring's moment
        about the palm (the palm is held at the gripper's angle by the wrist), then the
        palm's spring force's about the gripper's point p; and each jaw's position, velocity,
        angular velocity, spring force and torque before the substep (for
        :meth:`_handle_load`)."""
        k, kt, cl, cr, ka, ca, fmax, tmax = self.springs
        palm = self.palm
        ax, ay = palm.position
        avx, avy = palm.velocity
        fpx = ka * (tx - ax) + ca * (vpx - avx)
        fpy = ka * (ty - ay) + ca * (vpy - avy)
        f = math.hypot(fpx, fpy)
        if f > fmax:
            fpx, fpy = fpx * fmax / f, fpy * fmax / f
        nx, ny = -math.sin(ta), math.cos(ta)  # the gripper's z axis in the plane
        gsx = gsy = 0.0
        moments, before = [], []
        for sgn, body in zip(_SIDES, self.jaw_bodies):
            jx, jy = ax + sgn * off * nx, ay + sgn * off * ny
            px, py = body.position
            vx, vy = body.velocity
            om = body.angular_velocity
            gx = k * (jx - px) + cl * (avx - vx)
            gy = k * (jy - py) + cl * (avy - vy)
            f = math.hypot(gx, gy)
            if f > fmax:
                gx, gy = gx * fmax / f, gy * fmax / f
            tq = kt * _wrap(ta - body.angle) + cr * (omega - om)
            tq = max(-tmax, min(tmax, tq))
            _SET_FORCE(body, (gx, gy))
            _SET_TORQUE(body, tq)
            before.append((px, py, vx, vy, om, gx, gy, tq))
            gsx += gx
            gsy += gy
            moments.append(tq + (jx - ax) * gy - (jy - ay) * gx)
        _SET_FORCE(palm, (fpx - gsx, fpy - gsy))
        moments.append((ax - p[0]) * fpy - (ay - p[1]) * fpx)
        return fpx, fpy, moments, before

    def _handle_load(self, before, h: float) -> list:
        """The jaws' load on the handle over the substep just stepped (h, s), each jaw's
        contact impulse from its momentum balance (its springs, as ``before`` the substep,
        and the bar are the only forces on it; Chipmunk applies the impulses at the positions
        before the substep): per jaw, the force it pushed the bar with (N), and the moment of
        its contact impulse about the stem over h (N m: jm + r x j, r the jaw's centre; the
        handle gets minus it)."""
        m, J = self.v.jaw_mass, self.v.jaw_moment
        load = []
        for body, (px, py, vx, vy, om, gx, gy, tq) in zip(self.jaw_bodies, before):
            ux, uy = body.velocity
            jx, jy = m * (ux - vx) - gx * h, m * (uy - vy) - gy * h
            jm = J * (body.angular_velocity - om) - tq * h
            load.append((math.hypot(jx, jy) / h, (jm + px * jy - py * jx) / h))
        return load

    def _place_jaws(self, places, p, p0, dphi, dt):
        """The palm at p and the jaws at their places, moving as the gripper moved since the
        last step (from p0, turned by dphi)."""
        vel = ((p[0] - p0[0]) / dt, (p[1] - p0[1]) / dt)
        self.palm.position, self.palm.velocity, self.palm.force = p, vel, (0.0, 0.0)
        for body, b in zip(self.jaw_bodies, places):
            body.position = (b[0], b[1])
            body.angle = b[2]
            body.velocity = vel
            body.angular_velocity = _wrap(dphi) / dt
            body.force, body.torque = (0.0, 0.0), 0.0

    def _split(self, dt: float) -> tuple[int, float]:
        """The substeps of a unit step: their number and length."""
        n = max(1, int(round(dt / self.v.substep)))
        return n, dt / n

    def _substeps(self, n: int, h: float, torque: float | None = None) -> None:
        """n substeps of the space, the friction's cap set before each (and an applied
        torque on the handle, if given)."""
        for _ in range(n):
            if torque is not None:
                self.bar.torque = torque
            self._friction()
            self.space.step(h)
        self.angle, self.rate = self.bar.angle, self.bar.angular_velocity

    def _free_step(self, n, h) -> dict:
        """No jaws on the bar: the handle alone (nothing to step while it is at rest)."""
        bar = self.bar
        if bar.angular_velocity != 0.0 or bar.torque != 0.0:
            self._substeps(n, h)
        self.angle, self.rate = bar.angle, bar.angular_velocity
        return {"force": (0.0, 0.0), "torque": 0.0, "contact": (0.0, 0.0), "bar_torque": 0.0,
                "both": False}

    def _friction(self):
        if self.motor is not None:
            stuck = abs(self.bar.angular_velocity) < self.v.stick_rate
            if stuck != self.stuck:
                self.stuck = stuck
                _SET_MAX_FORCE(self.motor, self.v.breakaway_torque if stuck
                               else self.v.coulomb_torque)

    def apply_torque_impulse(self, impulse: float):
        """An angular impulse on the handle (N m s): for the physics checks."""
        self.bar.angular_velocity += impulse / self.v.inertia

    def step_alone(self, dt: float, torque: float = 0.0) -> None:
        """The handle alone for dt with a constant applied torque (physics checks)."""
        self._substeps(*self._split(dt), torque=torque)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _point_segment(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    L2 = ax * ax + ay * ay
    u = 0.0 if L2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / L2))
    return math.hypot(p[0] - a[0] - u * ax, p[1] - a[1] - u * ay)


def _segment_distance(a0, a1, b0, b1) -> float:
    """The distance between the segments a0-a1 and b0-b1 in the plane."""
    def cross(o, p, q):
        return (p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0])
    if cross(a0, a1, b0) * cross(a0, a1, b1) < 0 and cross(b0, b1, a0) * cross(b0, b1, a1) < 0:
        return 0.0
    return min(_point_segment(a0, b0, b1), _point_segment(a1, b0, b1),
               _point_segment(b0, a0, a1), _point_segment(b1, a0, a1))
