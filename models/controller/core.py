"""Core of the controller unit: teleoperation through the Fig. 6 command, and the DMP's
reproduction of the grasp approach with the grasp itself. Plain numpy, no FMI."""
from __future__ import annotations

import math
from enum import IntEnum
from pathlib import Path

import numpy as np

from ..lib import valve_task
from ..lib.arm5e import pose_matrix, pose_vector
from ..lib.dmp import DMP
from ..framework.shipped import shipped

TELEOP, AUTONOMOUS = 0, 1


class GraspState(IntEnum):
    """The controller's state: its ``grasp_state`` output is the integer (the traces record
    it; the port's description lists them). The grasp's states, then the turn task's after
    the grasp (turn_angle != 0)."""
    APPROACH = 0   # the DMP (teleoperation: the joystick) moves the grasp point to the handle
    CLOSING = 1    # the jaws told to close: holding close_time later
    HOLDING = 2    # the jaws closed (the grasp alone: done)
    FAILED = 3     # no grasp by the skill's end plus timeout, or the turn task's retries spent
    TURNING = 4    # the wrist turns the handle by the turn still to go, then holds turn_hold
    RELEASING = 5  # the jaws open, for close_time
    BACKING = 6    # the target backs off along the valve's axis to the viewing pose
    VIEWING = 7    # at rest at the viewing pose, the camera looking at the handle
    COMPLETE = 8   # turned, released, looked (done a step later)
    ABORTING = 9   # the safety watch tripped (or a grasp missed): the jaws open, back off
    SETTLING = 10  # at rest after the retreat; then approach again, or failed


JAWS = valve_task.Jaws()  # the gripper's geometry, as the controller knows its own hardware
SEEN_ANEW = math.radians(2.0)  # rad: the camera's angle moved this much: it saw the handle anew
# the jaws may be on the bar
TOUCHING = (GraspState.APPROACH, GraspState.CLOSING, GraspState.HOLDING, GraspState.TURNING,
            GraspState.RELEASING)
# the states in which the DMP's tick (step) moves the target in the turn task too; the turn
# task's handlers (ControllerCore.TASK_HANDLERS) take every other
DMP_STATES = (GraspState.APPROACH, GraspState.CLOSING)
DEFAULT_SKILL = Path(__file__).resolve().parent / "skill.json"
PACE_DT = 0.1  # s: the step of the open-loop path that gives the feed-forward's pace


def load_skill(path: str) -> DMP:
    """The skill file at ``path`` ("" for the default one shipped with the unit)."""
    file = Path(path) if path else shipped(__file__, DEFAULT_SKILL.name)
    try:
        text = file.read_text()
    except OSError as e:
        raise ValueError(f"controller: cannot read the skill file {file}: "
                         f"{e.strerror or e}") from None
    try:
        dmp = DMP.loads(text)
    except (ValueError, KeyError, TypeError) as e:
        raise ValueError(f"controller: {file} is not a skill file ({e})") from None
    if dmp.dim != 6:
        raise ValueError(f"controller: {file} is a {dmp.dim}-D skill; the grasp approach is "
                         "6-D (x, y, z, roll, pitch, yaw in the valve frame)")
    return dmp


# the roll error beyond which the open jaws' fingers come onto the bar, not around it
JAWS_ROLL = valve_task.Jaws().roll_tolerance


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


class ControllerCore:
    """See the unit's docstring (:mod:`models.controller`)."""

    def __init__(self, params):
        self.mode = int(params["mode"])
        self.valve = int(params["valve"])
        if self.mode not in (TELEOP, AUTONOMOUS) or not 1 <= self.valve <= 4:
            raise ValueError("controller: mode must be 0 (teleoperation) or 1 (autonomous), "
                             "valve 1 to 4")
        self.centre = np.asarray(params["valve_centres"], dtype=float).reshape(4, 3)[
            self.valve - 1]
        self.dmp = load_skill(str(params["skill"])) if self.mode == AUTONOMOUS else None
        self.phase_stop = float(params["phase_stop"])
        self.tol = float(params["grasp_tolerance"])
        self.roll_tol = float(params["grasp_roll_tolerance"])
        self.speed_tol = float(params["grasp_speed"])
        self.approach_tol = float(params["grasp_approach_tolerance"])
        self.timeout = float(params["timeout"])
        self.close_time = float(params["close_time"])
        self.leash = float(params["leash"])
        self.search_after = float(params["search_after"])
        self.search_speed, self.search_distance = (float(params["search_speed"]),
                                                   float(params["search_distance"]))
        self.velocity = "measured" if int(params["measured_velocity"]) else "skill"
        self.jaw_open, self.jaw_closed = (float(v) for v in params["jaw_command"])
        self.dmp_period = float(params["dmp_period"])
        self.turn_angle = float(params["turn_angle"])
        self.turn_sign = 1.0 if self.turn_angle >= 0 else -1.0
        self.turn_total = abs(self.turn_angle) + float(params["turn_overtravel"])
        self.turn_rate = float(params["turn_rate"])
        self.turn_hold = float(params["turn_hold"])
        self.back_speed = float(params["back_speed"])
        self.retreat_speed = float(params["retreat_speed"])
        self.view_distance = float(params["view_distance"])
        self.view_time = float(params["view_time"])
        self.view_reach = float(params["view_reach"])
        self.force_limit = float(params["force_limit"])
        self.torque_limit = float(params["torque_limit"])
        self.retreat = float(params["retreat"])
        self.settle_time = float(params["settle_time"])
        self.max_retries = int(params["max_retries"])
        self.rest_radius = float(params["rest_radius"])
        self.rest_timeout = float(params["rest_timeout"])
        self.release_delay = float(params["release_delay"])
        self.verify_tolerance = float(params["verify_tolerance"])
        self.grip_loss_time = float(params["grip_loss_time"])
        self.reopen = float(params["reopen_distance"])
        self.align = float(params["align_distance"])
        self.touch = float(params["touch_force"])
        self.touch_time = float(params["touch_time"])
        self.max_touches = int(params["max_touches"])
        # issue 30's closed-loop turn (both off: the paper's open-loop turn)
        self.stop_press = bool(params["stop_press"])
        self.verify_retry = bool(params["verify_retry"])
        self.roll_lo, self.roll_hi = (float(v) for v in params["roll_limits"])
        self.roll_margin = float(params["roll_margin"])
        if self.turn_total + 2 * self.roll_margin > self.roll_hi - self.roll_lo:
            raise ValueError("controller: the turn (turn_angle plus turn_overtravel) does not "
                             "fit in the wrist's roll_limits less roll_margin at both ends")
        if self.dmp is not None:  # the exact step at the paper's 10 Hz, once (any other
            self.dmp.tabulate(PACE_DT, self.dmp.duration_ + self.timeout)  # tick: solved)

    # ------------------------------------------------------------------ frames
    @property
    def turning_task(self) -> bool:
        return self.turn_angle != 0.0 and self.mode == AUTONOMOUS

    def _angle(self, inputs) -> float:
        """The handle's angle: as the controller believes it once it has turned it (the
        camera rarely sees the handle from the grasp), else the input's. Once the input has
        moved since the controller last let go of the handle (the camera saw it anew, from
        the re-approach), the input's, in its equivalent modulo pi nearest the belief: a
        handle dragged back as the jaws let go under a push is then approached as it is."""
        seen = float(inputs["handle_angle"][self.valve - 1])
        if self.believed is None:
            return seen
        if self.seen_at_release is not None and \
                abs(valve_task.bar_angle(seen - self.seen_at_release)) > SEEN_ANEW:
            self.believed += valve_task.bar_angle(seen - self.believed)
            self.seen_at_release = None
        return self.believed

    def _valve(self, inputs) -> np.ndarray:
        """T_WV0: the valve's frame at handle angle 0, whatever the handle's angle (the
        stem's axis and the panel's horizontal: the frame the approach is learned in; the
        handle's angle enters the roll alone, see :meth:`_measure`)."""
        return valve_task.valve_transform(inputs["panel_pose"], self.centre, 0.0)

    def _measure(self, inputs, T_WV0, angle: float):
        """The grasp frame in the valve frame T_WV0, its roll taken from the bar's (at
        ``angle``) and brought modulo pi near it. The position, pitch and yaw stay those of
        the unrolled frame: a handle at another angle is approached the same way, only the
        wrist rolls (in the handle's own frame they would mix with its roll)."""
        T_WG = valve_task.grasp_in_world(inputs["eta"], inputs["x_be"])
        x = valve_task.relative_pose(T_WV0, T_WG)
        x[3] = valve_task.bar_angle(x[3] - angle)
        return x, T_WG

    @staticmethod
    def _target(T_WV0, angle: float, pose) -> np.ndarray:
        """T_WG of ``pose`` (x, y, z, roll from the bar at ``angle``, pitch, yaw) in T_WV0."""
        return T_WV0 @ pose_matrix([pose[0], pose[1], pose[2], pose[3] + angle, pose[4],
                                    pose[5]])

    # ------------------------------------------------------------------ FMI-facing
    def reset(self, start, inputs):
        self.believed = None   # the handle's angle as the controller turned it (turn task)
        self.seen_at_release = None  # the camera's angle of it when the jaws let go
        self.start_angle = None
        self.retries = 0
        self.reopened = 0
        self.touches = 0
        self._untouched()
        self.dmp_clock = 0.0
        self.timer = 0.0
        self.delta = 0.0
        self.abort_at = 0.0
        self.handle_seen = 0.0
        self.roll_ref, self.roll_ref_on = 0.0, False
        self.a_grasp = self.q4_grasp = self.turn_to = self.back = 0.0
        self.hold_pose = np.zeros(6)
        self.rest_from = np.zeros(3)
        self.look = np.zeros(2)
        self.complete_for = 0
        self.lost_for = 0.0
        self.behind = 0.0
        self.waited = 0.0
        self.verified = False
        self.from_pose = np.eye(4)
        T_WV = self._valve(inputs)
        x, T_WG = self._measure(inputs, T_WV, self._angle(inputs))
        self.started = False
        if bool(inputs["panel_known"]):
            self._start(x)
        else:
            self.t_phase, self.x_prev, self.xd = 0.0, x, np.zeros(6)
        self.state = GraspState.APPROACH
        self.closed_at = None
        self.close_output = 0.0
        self.desired = x.copy()
        self.target = T_WG  # teleoperation: the target, kept in the world
        self.unknown_for = 0.0
        self.search_from = None
        self.velocity_w = np.zeros(3)
        self.gripper = self.jaw_open
        return self._outputs(x, T_WV, 0.0)

    def _start(self, x):
        """The reproduction starts from the measured pose x: the phase at 0, and the skill's
        open-loop path from here (its pace)."""
        self.started = True
        self.t_phase = 0.0
        self.x_prev = x
        self.xd = np.zeros(6)
        if self.dmp is not None:
            self.nominal_t, path = self.dmp.rollout(x, dt=PACE_DT,
                                                    duration=self.dmp.duration_ + self.timeout)
            self.nominal_v = np.gradient(path[:, :3], PACE_DT, axis=0)

    def step(self, t, dt, inputs):
        T_WV = self._valve(inputs)
        angle = self._angle(inputs)
        self.behind = self._vehicle_distance(inputs, T_WV)
        x, T_WG = self._measure(inputs, T_WV, angle)
        if not bool(inputs["panel_known"]):  # nothing to go by yet: hold, then search
            self.unknown_for += dt
            self.target, self.velocity_w = self._search(inputs, T_WG), np.zeros(3)
            self.x_prev = x
            return self._outputs(x, T_WV, t + dt)
        if not self.started:
            self._start(x)
        if self.mode == TELEOP:
            self._teleop(dt, inputs, T_WG)
            self.desired = valve_task.relative_pose(T_WV, self.target)
            self.desired[3] -= angle
            self.x_prev = x
        elif self.turning_task and self.state not in DMP_STATES:
            self._task(t, dt, inputs, x, T_WG)
            self.x_prev = x
        else:
            if self.touch > 0 and self.state == GraspState.CLOSING:
                self._feel(dt, inputs, x, T_WV)
            self.dmp_clock += dt
            if self.dmp_clock >= self.dmp_period - 1e-9:  # the DMP's tick
                self._reproduce(t, self.dmp_clock, x, T_WV, angle)
                self.dmp_clock = 0.0
                self.x_prev = x
            if self.turning_task:
                self.roll_ref, self.roll_ref_on = self._grasp_roll(), True
                self._watch(t + dt, inputs, T_WG)
        return self._outputs(x, T_WV, t + dt)

    # ------------------------------------------------------------------ the turn task
    def _remaining(self) -> float:
        """The gripper's turn still to go (rad, >= 0): the whole turn with its over-travel,
        less what the handle has turned already (as the controller believes it)."""
        done = 0.0 if self.believed is None else \
            self.turn_sign * (self.believed - self.start_angle)
        return max(0.0, self.turn_total - done)

    def _grasp_roll(self) -> float:
        """The wrist roll near which the reach unit picks the grasp's (of its equivalents
        modulo pi): the middle of the window from which the turn still to go stays inside the
        roll's limits (less the margin), so that the turn never runs into a limit."""
        turn = self.turn_sign * self._remaining()
        lo = self.roll_lo + self.roll_margin - min(0.0, turn)
        hi = self.roll_hi - self.roll_margin - max(0.0, turn)
        return 0.5 * (lo + hi)

    def _watch(self, t_end, inputs, T_WG) -> bool:
        """The safety watch (the paper's introduction: "suspend the task to avoid possible
        damages"): a contact force or torque beyond its limit while the jaws may be on the
        bar opens them and backs off. True if it tripped."""
        if self.state not in TOUCHING:
            return False
        if float(inputs["contact_force"]) <= self.force_limit and \
                abs(float(inputs["contact_torque"])) <= self.torque_limit:
            return False
        if self.stop_press and self.state == GraspState.RELEASING:
            return False  # the jaws open already: the stop's press lets go as they do
        if not self._on_stop():
            self._abort(t_end, T_WG, inputs)
        return True

    def _on_stop(self) -> bool:
        """With stop_press, once the handle has turned the whole quarter as the controller
        believes it (the turns of earlier grasps, as the camera saw them after an abort, and
        this grasp's): a trip (the watch's, or the grip lost) is the handle on its end stop,
        so released, believed there. True if so."""
        if not (self.stop_press and self.state == GraspState.TURNING):
            return False
        turned = self.turn_sign * (self.a_grasp - self.start_angle) + self.delta
        if turned < abs(self.turn_angle):
            return False
        self.believed = self.start_angle + self.turn_angle
        self.state, self.gripper, self.timer = GraspState.RELEASING, self.jaw_open, 0.0
        return True

    def _abort(self, t_end, T_WG, inputs):
        """Open the jaws and back off from the gripper's pose T_WG (aborting), the handle's
        angle as turned so far believed."""
        seen = float(inputs["handle_angle"][self.valve - 1])
        if self.state == GraspState.TURNING:
            self.believed = self.a_grasp + self.turn_sign * self.delta
            if self.verify_retry:  # closed loop: as the camera sees it (modulo pi, nearest)
                self.believed += valve_task.bar_angle(seen - self.believed)
        self.seen_at_release = seen
        self.state, self.gripper = GraspState.ABORTING, self.jaw_open
        self.abort_at, self.timer = t_end, 0.0
        self.closed_at = None
        self._untouched()
        self.from_pose, self.back = T_WG.copy(), 0.0
        self.velocity_w = np.zeros(3)

    def _task(self, t, dt, inputs, x, T_WG):
        """The turn task after the jaws closed, one step of dt (s) from t: the safety watch,
        then the handler of the state (:attr:`TASK_HANDLERS`): turn, release, back off to
        the viewing pose and look; or, on the watch's trip, open, back off, settle and
        approach again. x is the measured grasp pose (valve frame), T_WG the grasp frame."""
        t_end = t + dt
        # the angle this grasp turns from, on every step holding (the one on which the watch
        # trips included): the first grasp's is the task's start angle
        if self.state == GraspState.HOLDING:
            self.a_grasp = self.believed if self.believed is not None \
                else float(inputs["handle_angle"][self.valve - 1])
            if self.start_angle is None:
                self.start_angle = self.a_grasp
        V0 = self._valve(inputs)
        if not self._watch(t_end, inputs, T_WG):
            self.TASK_HANDLERS[self.state](self, t_end, dt, inputs, x, T_WG, V0)

    # The turn task's state handlers, each called as (self, t_end, dt, inputs, x, T_WG, V0)
    # on a step in its state the watch did not trip: t_end the step's end (s), V0 the valve's
    # frame at handle angle 0 (:meth:`_valve`).
    def _holding(self, t_end, dt, inputs, x, T_WG, V0):
        """The jaws closed: on the bar (the valve unit's grip), the turn begins, its target
        held where the grasp left it; missed, the jaws open and back off as on a trip."""
        if bool(inputs["gripping"]):
            self.state, self.delta, self.timer = GraspState.TURNING, 0.0, 0.0
            self.lost_for = 0.0
            self.q4_grasp = float(np.asarray(inputs["q"], float)[3])
            self.turn_to = self._remaining()
            self.hold_pose = self.desired.copy()
            self.velocity_w = np.zeros(3)  # the target turns in place
        else:
            self._abort(t_end, T_WG, inputs)

    def _turning(self, t_end, dt, inputs, x, T_WG, V0):
        """The wrist's turn delta (rad) grows at turn_rate to the turn still to go, then holds
        for turn_hold and the jaws open (releasing); the target turns about the valve's axis
        with it, the roll reference from the wrist's roll at the grasp. The grip lost for
        grip_loss_time: the bar slipped out, open and approach again."""
        if self._lost(dt, inputs):
            if not self._on_stop():
                self._abort(t_end, T_WG, inputs)
            return
        if self.delta < self.turn_to:
            self.delta = min(self.turn_to, self.delta + self.turn_rate * dt)
        else:
            self.timer += dt
            if self.timer >= self.turn_hold - 1e-9:
                self.believed = self.a_grasp + self.turn_sign * self.delta
                self.state, self.gripper, self.timer = GraspState.RELEASING, self.jaw_open, 0.0
        s = self.turn_sign * self.delta
        d = self.hold_pose
        self.target = self._on_bar(self._target(V0, self.a_grasp + s, [*d[:4], x[4], d[5]]))
        self.roll_ref = self.q4_grasp + s

    def _releasing(self, t_end, dt, inputs, x, T_WG, V0):
        """The jaws open for close_time, the target still; then backing off from it."""
        self.timer += dt
        if self.timer >= self.close_time - 1e-9:
            self.state, self.back, self.from_pose = GraspState.BACKING, 0.0, self.target.copy()

    def _backing(self, t_end, dt, inputs, x, T_WG, V0):
        """The target backs off at back_speed to the viewing pose: the target where, with the
        arm at its centre, the vehicle is view_distance behind the valve (the reach unit's
        centring brings it there); there, viewing."""
        far = self.back >= self.view_distance - self.view_reach
        self._back_off(dt, V0, self.back_speed, math.inf, hold=far)
        if far:
            self.state, self.timer, self.waited = GraspState.VIEWING, 0.0, 0.0

    def _aborting(self, t_end, dt, inputs, x, T_WG, V0):
        """The jaws open for release_delay, the target still; then the target backs off at
        retreat_speed to retreat (m), and settling once there and close_time after the
        trip."""
        if self.timer < self.release_delay - 1e-9:
            self.timer += dt  # the jaws open: back off once they have let go of the bar
            return
        self._back_off(dt, V0, self.retreat_speed, self.retreat)
        if self.back >= self.retreat and self.timer >= self.close_time - 1e-9:
            self.state, self.timer, self.waited = GraspState.SETTLING, 0.0, 0.0

    def _viewing(self, t_end, dt, inputs, x, T_WG, V0):
        """At rest for view_time: complete, the handle as seen the mean, modulo pi, over the
        look, verified within verify_tolerance of the start angle plus turn_angle."""
        if self._rest_and_look(dt, inputs, self.view_time):
            self.state = GraspState.COMPLETE
            self.handle_seen = 0.5 * math.atan2(self.look[1], self.look[0])
            goal = self.start_angle + self.turn_angle
            self.verified = abs(valve_task.bar_angle(self.handle_seen - goal)) <= \
                self.verify_tolerance
            if not self.verified and self.verify_retry and self.retries < self.max_retries:
                # the look says the turn fell short: approach again, the handle believed
                # where the camera saw it (its equivalent modulo pi nearest the belief)
                self.believed += valve_task.bar_angle(self.handle_seen - self.believed)
                self.seen_at_release = None
                self.state, self.timer, self.waited = GraspState.SETTLING, 0.0, 0.0

    def _settling(self, t_end, dt, inputs, x, T_WG, V0):
        """At rest for settle_time: approach again with the DMP from where the grasp point
        is (a retry), or failed once max_retries are spent."""
        if not self._rest_and_look(dt, inputs, self.settle_time):
            return
        if self.retries >= self.max_retries:
            self.state = GraspState.FAILED
        else:
            self.retries += 1
            self.state = GraspState.APPROACH
            self.dmp_clock = 0.0
            x_now, _ = self._measure(inputs, V0, self._angle(inputs))
            self._start(x_now)
            self.desired = x_now.copy()

    def _over(self, t_end, dt, inputs, x, T_WG, V0):
        """Complete, or failed: nothing moves (the target, its velocity and the jaws stay)."""

    TASK_HANDLERS = {GraspState.HOLDING: _holding, GraspState.TURNING: _turning,
                     GraspState.RELEASING: _releasing, GraspState.BACKING: _backing,
                     GraspState.ABORTING: _aborting, GraspState.VIEWING: _viewing,
                     GraspState.SETTLING: _settling, GraspState.COMPLETE: _over,
                     GraspState.FAILED: _over}

    def _back_off(self, dt, V0, speed: float, limit: float, hold: bool = False):
        """Backing off (backing, aborting): the distance ``back`` (m) grows at ``speed``
        (m/s) up to ``limit`` unless ``hold``, the target that far behind ``from_pose`` along
        the valve's axis (V0's x), moving at that velocity (world frame); the state's timer
        runs."""
        if self.back < limit and not hold:
            self.back = min(limit, self.back + speed * dt)
            self.velocity_w = -V0[:3, 0] * speed
        else:
            self.velocity_w = np.zeros(3)
        self.target = self.from_pose.copy()
        self.target[:3, 3] -= V0[:3, 0] * self.back
        self.timer += dt

    def _rest_and_look(self, dt, inputs, wait: float) -> bool:
        """A wait at rest (viewing, settling), the target still: the vehicle at rest within
        rest_radius of where the wait began, else it begins anew (the estimate's steps at the
        navigation's rate make a speed by difference noisy); the handle's angle summed into
        ``look`` as the unit vector at twice it (the bar: modulo pi). True once at rest for
        ``wait`` (s), or after rest_timeout in all (a vehicle that never settles)."""
        self.velocity_w = np.zeros(3)
        here = np.asarray(inputs["eta"], float)[:3]
        if self.timer == 0.0 or np.linalg.norm(here - self.rest_from) > self.rest_radius:
            self.rest_from, self.timer = here.copy(), 0.0
            self.look = np.zeros(2)
        self.timer += dt
        self.waited += dt
        a = 2.0 * float(inputs["handle_angle"][self.valve - 1])
        self.look += (math.cos(a), math.sin(a))
        return self.timer >= wait - 1e-9 or self.waited >= self.rest_timeout - 1e-9

    def _lost(self, dt, inputs) -> bool:
        """The grip lost for grip_loss_time in a row."""
        self.lost_for = 0.0 if bool(inputs["gripping"]) else self.lost_for + dt
        return self.lost_for >= self.grip_loss_time - 1e-9

    def _vehicle_distance(self, inputs, V) -> float:
        """How far the vehicle's origin is behind the valve along its axis (m)."""
        eta = np.asarray(inputs["eta"], float)
        return -float(V[:3, 0] @ (eta[:3] - V[:3, 3]))

    def _search(self, inputs, T_WG) -> np.ndarray:
        """Before the panel is known: hold the grasp frame where it is for ``search_after``
        seconds, then move it ahead along the vehicle's heading (level) at ``search_speed``,
        at most ``search_distance``, so that a start too far for the detector closes in on
        the panel ahead (autonomous mode only: a pilot flies the teleoperation)."""
        if self.mode != AUTONOMOUS or self.started or self.search_distance <= 0 \
                or self.unknown_for <= self.search_after:
            self.search_from = None
            return T_WG
        if self.search_from is None:
            yaw = float(np.asarray(inputs["eta"], float)[5])
            self.search_from = (T_WG.copy(), np.array([math.cos(yaw), math.sin(yaw), 0.0]),
                                self.unknown_for)
        T0, ahead, t0 = self.search_from
        T = T0.copy()
        T[:3, 3] += ahead * min(self.search_distance,
                                self.search_speed * (self.unknown_for - t0))
        return T

    def _teleop(self, dt, inputs, T_WG):
        j = np.asarray(inputs["joystick"], dtype=float)
        R_WB = pose_matrix(inputs["eta"])[:3, :3]
        T = self.target.copy()
        self.velocity_w = R_WB @ j[:3]
        T[:3, 3] += self.velocity_w * dt
        off = T[:3, 3] - T_WG[:3, 3]
        d = float(np.linalg.norm(off))
        if d > self.leash:  # the target stays within the leash of the grasp point
            T[:3, 3] = T_WG[:3, 3] + off * (self.leash / d)
        a = float(j[3]) * dt  # wrist roll about the grasp frame's approach axis
        c, s = math.cos(a), math.sin(a)
        T[:3, :3] = T[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        self.target = T
        if float(inputs["grip"]) > 0.5 and self.state == GraspState.APPROACH:
            self.state, self.gripper = GraspState.CLOSING, self.jaw_closed

    def _reproduce(self, t, dt, x, T_WV, angle: float):
        dmp = self.dmp
        g = valve_task.grasp_geometry(pose_matrix(x))  # the measured grasp on the bar
        if self.velocity == "measured":
            d = x - self.x_prev
            d[3:] = _wrap(d[3:])
            xd = d / dt
        else:  # the skill's own velocity, from its last step
            xd = self.xd
        # the skill goes on pulling toward its goal while closing
        if self.state != GraspState.FAILED:
            rate = 1.0
            if self.phase_stop > 0:  # Ijspeert et al. 2013: the phase waits for the pose
                err = float(np.sum((x[:3] - self.desired[:3]) ** 2))
                rate = 1.0 / (1.0 + self.phase_stop * err)
            nxt, self.xd = dmp.step(self.t_phase, x, xd, dt)
            self.t_phase += rate * dt
            if self.align > 0 and self.state == GraspState.APPROACH and g["roll"] > JAWS_ROLL:
                nxt = nxt.copy()  # not onto the bar before the roll is the bar's
                nxt[0] = min(nxt[0], -self.align)
            self.desired = nxt
            self.velocity_w = T_WV[:3, :3] @ self._pace(self.t_phase)
        else:
            self.velocity_w = np.zeros(3)
        if self.state == GraspState.APPROACH:
            if g["distance"] < self.tol and g["roll"] < self.roll_tol and \
                    g["approach"] < self.approach_tol and \
                    float(np.linalg.norm(self._measured_speed(x, dt))) < self.speed_tol:
                self.state, self.gripper = GraspState.CLOSING, self.jaw_closed
            elif self.t_phase > dmp.duration_ + self.timeout:
                self.state = GraspState.FAILED
        elif self.state == GraspState.CLOSING and self.reopen > 0 and \
                self._off_bar(x, T_WV) > self.reopen:
            # the grasp point moved off before the jaws held (a push): open, approach on
            self.state, self.gripper, self.closed_at = GraspState.APPROACH, self.jaw_open, None
            self.reopened += 1
            self._untouched()
        # the arm is underactuated: the position fixes the approach axis, the wrist only the
        # roll; so the target keeps the measured pitch, asks for the desired roll, and for the
        # desired yaw, which only the vehicle's heading can give (the reach unit turns it)
        self.target = self._on_bar(
            self._target(T_WV, angle, [*self.desired[:4], x[4], self.desired[5]]))

    def _untouched(self):
        """This grasp's touch forgotten (the jaws open: a new approach)."""
        self.touch_offset = 0.0        # m: the grasp target's shift across the jaws (G's z)
        self.felt, self.tare = 0, None  # this grasp's touches; the open jaws' forces
        self.feeling, self.feel_timer = False, 0.0

    def _jaw_axis(self, T_WV0) -> np.ndarray:
        """The jaws' axis (the grasp target's z) in the valve frame T_WV0 (the handle's angle
        in it: a turned handle's bar lies turned in that frame)."""
        return T_WV0[:3, :3].T @ self.target[:3, 2]

    def _feel(self, dt: float, inputs, x, T_WV0):
        """The touch (touch_force): closing jaws of which one measures the bar (its force
        less the open jaws', the tare taken as they begin to close), the other under half the
        threshold, stop where they are, and the grasp target moves across them to where the
        bar is: from the grasp point as measured (x, valve frame: a push on the jaw moves it
        off the target) by that jaw's half-gap less the bar's radius, to that jaw's side
        (along the target's z; T_WV0 the valve's frame at angle 0). Once neither measures it
        (the gripper moved off the bar), or after touch_time, they close again; the jaws'
        close_time counts from then."""
        f = np.asarray(inputs["jaw_forces"], dtype=float)
        if self.tare is None:
            self.tare = f.copy()
        f = f - self.tare
        if self.feeling:
            self.feel_timer += dt
            if bool(np.all(f < self.touch)) or self.feel_timer >= self.touch_time - 1e-9:
                self.feeling, self.gripper, self.closed_at = False, self.jaw_closed, None
            return
        on = f > self.touch
        # one jaw on the bar, the other clear of it (under half the threshold: not both on it)
        if int(on.sum()) != 1 or float(f[~on][0]) >= 0.5 * self.touch or \
                self.felt >= self.max_touches:
            return
        opening = float(inputs["jaw_opening"])
        side = 1.0 if on[0] else -1.0  # the first jaw on G's +z side
        z = self._jaw_axis(T_WV0)
        drift = float((x[:3] - self.desired[:3]) @ z) - self.touch_offset
        self.touch_offset += drift + side * (valve_task.half_gap(JAWS, opening)
                                             - JAWS.bar_radius)
        self.gripper = opening
        self.feeling, self.feel_timer = True, 0.0
        self.felt += 1
        self.touches += 1

    def _on_bar(self, T) -> np.ndarray:
        """The grasp target T (world) shifted across the jaws by the touch's offset."""
        if self.touch_offset == 0.0:
            return T
        T = T.copy()
        T[:3, 3] += self.touch_offset * T[:3, 2]
        return T

    def _off_bar(self, x, T_WV0) -> float:
        """The measured grasp point's distance (m) from the path from the valve's centre to
        where the touch found it (the centre, with no touch): a point moving to the touched
        centre is on its way, not pushed off."""
        z = self._jaw_axis(T_WV0)
        along = min(max(float(x[:3] @ z) / self.touch_offset, 0.0), 1.0) \
            if self.touch_offset != 0.0 else 0.0
        return float(np.linalg.norm(x[:3] - along * self.touch_offset * z))

    def _measured_speed(self, x, dt: float) -> np.ndarray:
        """The grasp point's velocity (valve frame) over the last tick, by difference."""
        return (x[:3] - self.x_prev[:3]) / dt

    def _pace(self, t: float) -> np.ndarray:
        """The velocity (valve frame) of the skill's open-loop path from the start at time t:
        the pace for the reach unit's feed-forward. Not the velocity of the step from the
        measured pose: that one answers the measured pose with the stiffness (up to 65 1/s^2)
        and, fed forward to the vehicle, made the heave oscillate (4 cm, 1.4 s)."""
        return np.array([np.interp(t, self.nominal_t, self.nominal_v[:, j]) for j in range(3)])

    def _outputs(self, x, T_WV, t):
        self.complete_for = self.complete_for + 1 if self.state == GraspState.COMPLETE else 0
        if self.state == GraspState.CLOSING and not self.feeling:
            if self.closed_at is None:
                self.closed_at = t
                self.close_output = t
            elif t - self.closed_at >= self.close_time - 1e-9:
                self.state = GraspState.HOLDING
        dur = self.dmp.duration_ if self.dmp is not None else 0.0
        # the skill's clock: it starts once the panel is known (and waits with phase stopping)
        mean = self.dmp.mean_at(self.t_phase) if self.dmp is not None and self.started \
            else None
        ref = float(np.linalg.norm(x[:3] - mean[:3])) if mean is not None else 0.0
        return {"ee_target": pose_vector(self.target), "ee_velocity": self.velocity_w,
                "gripper_cmd": self.gripper,
                "phase": math.exp(-self.dmp.alpha * self.t_phase) if self.dmp else 1.0,
                "phase_time": self.t_phase, "skill_duration": dur,
                "desired": self.desired.copy(), "measured": x.copy(),
                "grasp_state": int(self.state),
                # the turn task is done one step after complete: handle_seen reaches the
                # units that judge it before a run stopped on done ends
                "done": self.state == GraspState.FAILED or self.complete_for > 1
                if self.turning_task else self.state in (GraspState.HOLDING, GraspState.FAILED),
                "complete": self.state == GraspState.COMPLETE,
                "not_complete": self.state != GraspState.COMPLETE,
                "valve_index": self.valve, "closed_at": self.close_output,
                "mean_demo_error": ref, "roll_ref": self.roll_ref,
                "roll_ref_on": self.roll_ref_on, "retries": self.retries,
                "reopened": self.reopened, "touches": self.touches,
                "touch_offset": self.touch_offset,
                "abort_at": self.abort_at, "turn_progress": self.turn_sign * self.delta,
                "handle_seen": self.handle_seen, "behind_valve": self.behind,
                "verified": self.verified}
