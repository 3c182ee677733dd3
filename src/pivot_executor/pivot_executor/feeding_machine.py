# Copyright 2026 pivot_feeder_ws maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The feeding state machine, ROS-free: events in, commands out.

In: the camera's sightings, the results of the arm's and gripper's commands (motion status,
joint states), the planner's answers, parts the world removed, the clock (tick). Out: the
commands in ``commands`` (feeding_io: arm motions, gripper commands, the belt's speed, plan
requests, each part's one outcome), which the executor node turns into messages. Every part
that enters the pick zone ends fed, recirculated with a reason, or failed, exactly once
(feeding.FeedingLedger).

One part is fed at a time (the job): it is taken on when at rest in the pick zone, planned
from its observed orientation (a plan is reused for parts in the same stable pose), then
each grasp is a sequence of actions (grasp_sequence): approach with open jaws, close, lift
and let it pivot, carry while the wrist turns, let the swing settle, set down, release.
After each grasp the next sighting at rest tells where it went: the next step, a re-plan
(a failed attempt), a yaw correction by a transfer, or fed. After its last set-down the arm
moves on while the camera confirms the part at the output (verifying); a failed set-down
takes the arm back.
"""

from dataclasses import dataclass
import math
import time
from typing import Optional

import numpy as np

from pivot_planner.core.symmetry import part_symmetry

from .camera_watch import CameraWatch
from .feeding import FAILED, FED, RECIRCULATED
from .feeding_io import (NOT_AT_REST, BeltSpeed, CellSettings, PartEnded, PlanRequest,
                         PlanWithdrawn)
from .grasp_preparation import GraspPreparation, GraspRefused, PlanCache
from .grasp_sequence import (AwaitVerified, CloseJaws, MotionChannel, Settle, Together,
                             release_actions)
from .pivot_motion import SETTLED_FOR, SETTLED_SPEED, part_inertia
from .target_pose import final_set_down

__all__ = ['FeedingMachine', 'Job', 'MOTION_TIMEOUT', 'PLAN_TIMEOUT', 'VANISHED_AFTER',
           'OUTPUT_RADIUS']

MOTION_TIMEOUT = 8.0   # [s] a command without a status by then has failed
# A service request can be lost (a response writer not yet matched right after discovery);
# one unanswered this long [s of wall time: planning is computation] is asked again.
PLAN_TIMEOUT = 10.0
VANISHED_AFTER = 3.0    # [s of camera watch] a part not handled and not seen has left the cell
OUTPUT_RADIUS = 0.05    # [m] a part at rest this near the output place was set down there
SEEN_RECENTLY = 1.0     # [s] a sighting older than this no longer tells where a part is


@dataclass
class Job:
    """The part being fed (or awaiting confirmation at the output) and its grasp's progress."""

    record: object                  # its feeding.PartRecord
    since: float                    # only sightings from then on tell where it is now [s]
    plan: Optional[tuple] = None    # PlannedStep, ...; () a transfer only
    step: int = 0                   # the plan step under way
    close_command: Optional[tuple] = None   # (source, command id) of the jaws' close
    off_belt: bool = False          # in the jaws, or set down beside the belt
    planning: Optional[tuple] = None   # (PlanRequest, wall time asked, Sighting)
    expected_pose: Optional[int] = None   # the pose the last set-down should leave it on
    final: bool = False             # the last set-down was the plan's last
    give_up: Optional[tuple] = None  # (reason, code): recirculate once the arm is clear

    @property
    def instance_id(self):
        return self.record.instance_id

    @property
    def part_type(self):
        return self.record.part_type


@dataclass
class _AwaitCommands:
    pending: set                    # {(source, command id)} not yet done
    deadline: float                 # [s] a command without a status by then has failed


@dataclass
class _AwaitSettle:
    since: float
    latest: float


class _AwaitConfirmation:
    """The jaws wait for the camera to confirm the part set down before (verifying)."""


class FeedingMachine:
    """
    The executor's feeding logic; see the module docstring.

    ``parts``: part type -> part_library.LibraryPart; ``gripper``: the mounted
    gripper.GripperModel; ``ledger``: a feeding.FeedingLedger (restarted: one read from its
    file, ``restarted`` true); ``log``: a logger (info, warning, debug, error);
    ``planner_ready``: whether the planner's service is there now; ``wall``: the wall clock
    for the planner's timeout.
    """

    def __init__(self, parts, gripper, ledger, settings=CellSettings(), log=None,
                 feeding=False, restarted=False, planner_ready=lambda: True,
                 wall=time.monotonic):
        self.parts = parts
        self.gripper = gripper
        self.ledger = ledger
        self.log = log
        self.camera = CameraWatch(settings.camera_timeout, log)
        self.settings = settings
        self._planner_ready = planner_ready
        self._wall = wall
        # A part waits for a plan while the planner's service is not there (a lockstep world
        # waits with it: how long the planner takes to come up is not the world's).
        self.awaiting_planner = False
        # A target is a pose class and a yaw modulo the part's symmetry (target_pose).
        self.symmetries = {t: part_symmetry(info.model) for t, info in parts.items()}
        self.inertias = {t: part_inertia(info.model, info.definition.density)
                         for t, info in parts.items()}
        self.targets = {t: (info.definition.default_target_pose,
                            info.definition.default_target_yaw) for t, info in parts.items()}
        self.pose_counts = {t: len(info.poses) for t, info in parts.items()}
        self.commands = []              # feeding_io commands not yet taken (take_commands)
        self._now = 0.0                 # the time of the input being handled [s]
        self.sightings = {}             # instance id -> (sim time seen, Sighting)
        self.wanted = set()             # instance ids a feed_part goal asks for
        self.feeding = bool(feeding)
        # Restarted on a ledger file: the cell goes on as the last run left it (feeding or
        # not), the part that was in the jaws is released and taken on again, and every part
        # still open is taken on where the camera finds it at rest (_recover_in_hand,
        # _recovered_part).
        if restarted and ledger.feeding is not None:
            self.feeding = ledger.feeding
        ledger.set_feeding(self.feeding)
        in_hand = ledger.records.get(ledger.in_hand) if restarted else None
        self._in_hand_at_restart = in_hand if in_hand is not None and \
            in_hand.outcome is None else None
        self._recovering = {r.instance_id for r in ledger.open_parts()} if restarted else set()
        if self._in_hand_at_restart is not None:   # (kept in the file until its job ends)
            self._recovering.discard(in_hand.instance_id)
        self.phase = 'IDLE'             # an ExecutorState phase name
        self.job = None                 # the part being fed
        # The part last set down at the output, until the camera has seen it there at rest
        # (see _hand_off).
        self.verifying = None
        self._queue = []                # the remaining actions of the current grasp
        self._waiting = None            # _AwaitCommands, _AwaitSettle or _AwaitConfirmation
        self.motion = MotionChannel(self.commands)
        self._plan_token = 0
        self._jaw_yaw = 0.0
        self._swinging_at = 0.0         # sim time the pads' encoders last showed a swing
        self._settled_speed = SETTLED_SPEED   # [rad/s] the current grasp's settle rule
        self._plans = PlanCache()       # plan key -> steps: see _request_plan
        self.grasps = GraspPreparation(parts, gripper, self.symmetries, self.inertias)

    # -- the node's side ---------------------------------------------------------------------
    @property
    def settings(self) -> CellSettings:
        """Return the cell's CellSettings (the node's parameters); assign to change them."""
        return self._settings

    @settings.setter
    def settings(self, settings: CellSettings):
        self._settings = settings
        self.camera.timeout = settings.camera_timeout

    def take_commands(self):
        """Return the commands given since the last call, in order, and forget them."""
        commands = list(self.commands)
        self.commands.clear()     # (the same list: the motion channel appends to it)
        return commands

    def set_feeding(self, feeding: bool):
        self.feeding = bool(feeding)
        self.ledger.set_feeding(self.feeding)

    # -- inputs ------------------------------------------------------------------------------
    def sighted(self, now, sightings, drive=True):
        """
        Take a camera frame: remember each part's newest sighting, record arrivals.

        What the camera sees decides what the arm does next (take a part on, plan, confirm
        a set-down): with ``drive``, at once rather than at the next tick.
        """
        self._now = now
        expected = self._in_last_view() if not sightings else ()
        if expected:
            self.camera.blind(now, len(expected))
        else:
            self.camera.heard(now)
        for sighting in sightings:
            self.sightings[sighting.instance_id] = (now, sighting)
            if sighting.instance_id not in self.ledger.records and \
                    self._in_pick_zone(sighting):
                self.ledger.arrive(sighting.instance_id, sighting.part_type, now)
        if drive and (self.job is None or self.verifying is not None or
                      (self._waiting is None and not self._queue)):
            self._drive(now)

    def _in_last_view(self):
        """
        Return the ids of the parts the last accepted frame showed, not in hand, not ended.

        On the belt upstream too, and the part set down awaiting confirmation. An empty frame
        while such parts lay in view means a blind camera (CameraWatch): a part leaves the
        view in the jaws, by its outcome or by the world's removed_parts, not all at once and
        silently.
        """
        heard_at = self.camera.heard_at
        in_hand = self.job is not None and (bool(self._queue) or self._waiting is not None)
        handled = {self.job.instance_id} if in_hand else set()
        records = self.ledger.records
        return [instance_id for instance_id, (seen, _) in self.sightings.items()
                if seen == heard_at and instance_id not in handled and
                (instance_id not in records or records[instance_id].outcome is None)]

    def removed(self, now, instance_id, part_type, code, reason):
        """
        Give a part the world sent to recirculation by itself its one outcome.

        Off the belt's end, or onto the floor: even if the camera never saw it.
        """
        self._now = now
        self.ledger.arrive(instance_id, part_type, now)
        for job in (self.job, self.verifying):
            if job is not None and job.instance_id == instance_id:
                self._finish(RECIRCULATED, reason, code=code, job=job, remove=False)
                return
        self._close_unhandled(self.ledger.records[instance_id], reason, now, code)

    def world_reset(self, now, reason):
        """End every part of a world that is gone (the sim restarted, or reset_world)."""
        self._now = now
        self.log.warning(reason)
        for job in (self.job, self.verifying):
            if job is not None:
                self._finish(RECIRCULATED, reason, code='NO_DETECTION', job=job, remove=False)
        for record in self.ledger.open_parts():
            self._close_unhandled(record, reason, now)
        self.sightings.clear()
        self.phase = 'WAITING_FOR_PART' if self.feeding else 'IDLE'

    def joint_state(self, now, stamp, jaw_yaw, pad_turn_speed, positions, velocities,
                    active=True):
        """
        Take the arm's and the pads' encoders (joint_states stamped ``stamp``).

        ``jaw_yaw``: the jaws' closing direction about the vertical [rad] (None: unknown);
        ``pad_turn_speed``: the part's turn in the jaws [rad/s] (None: unknown);
        ``positions``, ``velocities``: j1..j4 (None: not in this message).
        """
        self._now = now
        if jaw_yaw is not None:
            self._jaw_yaw = jaw_yaw
        if pad_turn_speed is not None and abs(pad_turn_speed) > self._settled_speed:
            self._swinging_at = max(self._swinging_at, stamp)
        if active and self.job is not None and isinstance(self._waiting, _AwaitSettle):
            # At the encoders' rate rather than the tick's: the set-down starts as soon as
            # the swing has settled.
            self._end_settle(now)
        if positions is not None:
            self.motion.joints = (positions, velocities)
            arrival = self.motion.arm_arrival(stamp)
            if arrival is not None:
                self.command_result(now, *arrival, active=active)

    def command_result(self, now, key, succeeded, message, grasped=0, active=True):
        """
        Go on with the grasp sequence once the command ``key`` is done, or count the failure.

        ``key``: (ARM or GRIPPER, command id); ``grasped``: the part between the pads after
        a close (0: none).
        """
        self._now = now
        if not isinstance(self._waiting, _AwaitCommands) or key not in self._waiting.pending:
            return
        self._waiting.pending.discard(key)
        job = self.job
        if not succeeded:
            self._waiting = None
            self._grasp_failed(now, f'motion failed: {message}')
            return
        if key == job.close_command:
            if grasped != job.instance_id:
                self._waiting = None
                self._grasp_failed(now, 'missed grasp: the jaws closed without the part')
                return
            job.off_belt = True
        if not self._waiting.pending and active:
            # The next command now rather than on the next tick (while inactive, resume).
            self._next_action(now)

    def plan_answered(self, now, token, answer):
        """Take the planner's answer to the request ``token`` (None: it failed, ask again)."""
        self._now = now
        job = self.job
        if job is None or job.planning is None or job.planning[0].token != token:
            return   # the answer to a request given up on, or for a part that has ended
        request, _, sighting = job.planning
        job.planning = None
        if answer is None or answer.code == 'NOT_AT_REST' or \
                (answer.code == 'SUCCESS' and not answer.start_at_rest):
            # Lost, or moving or leaning: plan again once the part is seen at rest.
            job.since = now
            return
        if answer.code != 'SUCCESS':
            self._finish(RECIRCULATED, f'no plan: {answer.message}', code=answer.code)
            return
        key = self._plan_key(request.part_type, answer.start_pose_id, request.goal_pose_id,
                             request.goal_yaw)
        self._plans.put(key, now, answer.steps)
        self._begin_plan(tuple(answer.steps), sighting, now)

    def tick(self, now):
        """Drive the machine on the clock (the node's 20 Hz of sim time)."""
        self._now = now
        self.camera.check(now)
        self._account_vanished(now)
        self._drive(now)

    def resume(self, now):
        """
        Go on after a pause (lifecycle activate).

        The waits of the part in hand start again now: a command sent before the pause gets
        MOTION_TIMEOUT from here, and if its status came while paused the sequence goes on.
        """
        self._now = now
        for job in (self.job, self.verifying):
            if job is not None:
                job.since = now
        if isinstance(self._waiting, _AwaitCommands):
            if self._waiting.pending:
                self._waiting.deadline = now + MOTION_TIMEOUT
            elif self.job is not None:
                self._next_action(now)

    def end_all(self, now, reason, code):
        """End every open part, recirculated with ``reason``, and take each out of the world."""
        self._now = now
        for job in (self.job, self.verifying):
            if job is not None:
                self._finish(RECIRCULATED, reason, code=code, job=job)
        for record in self.ledger.open_parts():
            self._close_unhandled(record, reason, now, remove=True)
        self.job, self.verifying, self._queue, self._waiting = None, None, [], None

    def internal_error(self, now, error):
        """End the parts in hand as failed with ``error``; the machine goes on."""
        self._now = now
        self.log.error(f'internal error: {type(error).__name__}: {error}')
        try:
            for job in (self.job, self.verifying):
                if job is not None:
                    self._finish(FAILED, f'internal error: {error}', job=job)
        except Exception as second:  # the book-keeping itself failed: drop the parts in hand
            self.log.error(f'internal error ending the parts in hand: '
                           f'{type(second).__name__}: {second}')
            self.job, self.verifying, self._queue, self._waiting = None, None, [], None

    def brings_wanted_part(self, now):
        """Tell whether a feed_part goal's part lies upstream of the pick zone (belt brings it)."""
        for instance_id in self.wanted:
            seen = self.sightings.get(instance_id)
            if seen is None or now - seen[0] >= SEEN_RECENTLY:
                continue
            centre = self._centre(seen[1])
            if centre[0] < self.settings.pick_zone_x_min and self._on_belt(seen[1], centre):
                return True
        return False

    # -- where parts are ---------------------------------------------------------------------
    def _centre(self, sighting):
        info = self.parts.get(sighting.part_type)
        return sighting.position + (sighting.rotation @ info.model.com if info else 0.0)

    def _on_belt(self, sighting, centre=None):
        centre = self._centre(sighting) if centre is None else centre
        return bool(abs(centre[1]) <= self.settings.belt_half_width)

    def _in_pick_zone(self, sighting):
        centre = self._centre(sighting)
        return bool(self.settings.pick_zone_x_min <= centre[0] <=
                    self.settings.pick_zone_x_max and self._on_belt(sighting, centre))

    def _waiting_parts(self, now):
        """Return the sightings (last second) of parts in the pick zone without an outcome."""
        return [s for seen, s in self.sightings.values()
                if now - seen < SEEN_RECENTLY and self._in_pick_zone(s) and
                self.ledger.records.get(s.instance_id) is not None and
                self.ledger.records[s.instance_id].outcome is None]

    def _set_belt(self, now, speed):
        """Command the belt; it holds while the camera is silent (CameraWatch)."""
        if not self.camera.live(now):
            speed = 0.0
        self.commands.append(BeltSpeed(float(speed)))

    def _run_belt_behind(self, job, now):
        """
        Run the belt while the part being fed is off it, until a part is in the pick zone.

        While the part being fed is off the belt (in the jaws, or set down beside it), the
        belt brings the next part into the pick zone and stops when one is there.
        """
        waiting = any(s.instance_id != job.instance_id for s in self._waiting_parts(now))
        run = self.feeding and job.off_belt and not waiting
        self._set_belt(now, self.settings.belt_speed if run else 0.0)

    # -- the job -----------------------------------------------------------------------------
    def _drive(self, now):
        """
        Confirm the last set-down, take a part on, start its plan, send its first command.

        In one go rather than one tick each (a tick is 0.05 s of sim time); _advance also
        watches the settle and the command deadlines, once every tick.
        """
        if self.verifying is not None:
            self._check_verifying(now)
        for attempt in range(4):
            if self.job is None:
                self._look_for_part(now)
            job = self.job
            if job is None or (attempt > 0 and self._waiting is not None):
                break
            before = self._progress(job)
            self._advance(now)
            if self.job is job and self._progress(job) == before:
                break

    def _progress(self, job):
        """Return what tells whether _advance moved the job on."""
        return (len(self._queue), job.planning[0].token if job.planning else None,
                id(job.plan), job.step)

    def _recover_in_hand(self, now):
        """
        Release the part that was in hand when the last run stopped, and take it on again.

        The jaws may hold it (the camera does not report a held part): they open and the arm
        goes to the safe point, as after a failed grasp; the part is then planned from where
        it comes to rest. The interrupted grasp counts as a failed attempt.
        """
        record, self._in_hand_at_restart = self._in_hand_at_restart, None
        self.job = Job(record, now)
        self.phase = 'RELEASE'
        self.log.warning(f'part {record.instance_id} was in hand when the executor stopped: '
                         f'releasing it and taking it on again')
        self._grasp_failed(now, 'grasp interrupted by an executor restart', release=True)

    def _recovered_part(self, now):
        """
        Take on a part open at the restart, found at rest off the pick zone; or confirm it fed.

        A part the last run had set down (at the output, or the regrasp spot) has no job that
        would find it there: at the output in its target it is fed, anywhere else it is taken
        on from where it lies. Parts in the pick zone come by the usual way.
        """
        settings = self.settings
        for instance_id in sorted(self._recovering):
            seen = self.sightings.get(instance_id)
            record = self.ledger.records.get(instance_id)
            if record is None or record.outcome is not None:
                self._recovering.discard(instance_id)
                continue
            if seen is None or now - seen[0] >= SEEN_RECENTLY or not seen[1].at_rest or \
                    self._in_pick_zone(seen[1]) or seen[1].part_type not in self.parts:
                continue
            self._recovering.discard(instance_id)
            self.job = Job(record, seen[0])
            centre = self._centre(seen[1])
            at_output = math.hypot(centre[0] - settings.place_x, centre[1] - settings.place_y) \
                <= OUTPUT_RADIUS
            if at_output and self._final_outcome(seen[1]).failure is None:
                self._finish(FED, '')
                continue
            self.phase = 'PLANNING'
            self.log.info(f'part {instance_id}: found at rest after the restart; taken on '
                          f'again')
            return True
        return False

    def _look_for_part(self, now):
        if self._in_hand_at_restart is not None and \
                self._in_hand_at_restart.outcome is not None:   # closed meanwhile (a reset)
            self._in_hand_at_restart = None
        if self._in_hand_at_restart is not None:
            if self.motion.joints is not None:     # the release moves the arm
                self._recover_in_hand(now)
            return
        if self._recovering and self._recovered_part(now):
            return
        # A part awaiting confirmation may have fallen back into the pick zone (a grasp that
        # slipped): it stays with _check_verifying, which takes the arm back to it.
        confirming = self.verifying.instance_id if self.verifying is not None else None
        candidates = [s for s in self._waiting_parts(now)
                      if (self.feeding or s.instance_id in self.wanted) and
                      s.instance_id != confirming]
        if not candidates:
            self.phase = 'WAITING_FOR_PART' if self.feeding else 'IDLE'
            run = self.feeding or self.brings_wanted_part(now)
            self._set_belt(now, self.settings.belt_speed if run else 0.0)
            return
        self._set_belt(now, 0.0)
        sighting = min(candidates, key=lambda s: s.instance_id)
        record = self.ledger.records[sighting.instance_id]
        # A part seen at rest was not riding the belt then: that sighting already tells its
        # pose, and saves waiting for the next camera frame.
        seen_at = self.sightings[sighting.instance_id][0]
        self.job = Job(record, seen_at if sighting.at_rest else now)
        self.phase = 'PLANNING'
        self.log.debug(f'part {sighting.instance_id}: taken on')

    def _advance(self, now):
        job = self.job
        if job.part_type not in self.parts:
            self._finish(RECIRCULATED, f'unknown part type {job.part_type!r}')
            return
        self._run_belt_behind(job, now)
        waiting = self._waiting
        if waiting is not None:
            if isinstance(waiting, _AwaitSettle):
                self._end_settle(now)
            elif isinstance(waiting, _AwaitCommands) and now > waiting.deadline:
                self._waiting = None
                self._grasp_failed(now, 'a motion command got no status in time')
            elif isinstance(waiting, _AwaitConfirmation) and self.verifying is None:
                self._next_action(now)
            return
        if self._queue:
            self._run_action(self._queue.pop(0), now)
            return
        if job.planning is not None:
            request, asked, _ = job.planning
            if self._wall() - asked > PLAN_TIMEOUT:
                self.log.warning(f'part {job.instance_id}: no answer from the planner in '
                                 f'{PLAN_TIMEOUT:.0f} s; asking again')
                self.commands.append(PlanWithdrawn(request.token))
                job.planning = None
                job.since = now
            return
        if job.give_up is not None:
            self._finish(RECIRCULATED, job.give_up[0], code=job.give_up[1])
            return
        if job.final and job.expected_pose is not None and self.verifying is None:
            self._hand_off(job)
            return
        # Nothing queued: observe, then plan or verify.
        seen = self.sightings.get(job.instance_id)
        fresh = seen is not None and seen[0] >= job.since
        if not fresh or not seen[1].at_rest:
            if self.camera.watched(now, job.since) > self.settings.rest_timeout:
                if job.expected_pose is not None and seen is None:
                    self._finish(RECIRCULATED, 'part lost: not seen after the grasp')
                else:
                    self._finish(RECIRCULATED, 'part not seen at rest in time')
            return
        sighting = seen[1]
        if not self._on_belt(sighting):
            job.off_belt = True
        if job.expected_pose is not None:
            if not job.final and sighting.stable_pose_id == job.expected_pose:
                job.step += 1
                self._start_grasp(sighting, now)
                return
            failure = self._set_down_failure(job, sighting)
            if failure is None:
                self._finish(FED, '')
            else:
                self._set_down_went_wrong(sighting, failure, now)
            return
        self._request_plan(sighting, now)

    def _end_settle(self, now):
        """End the wait for the swing once it has settled (or the wait is over): set down."""
        if now >= self._waiting.latest or \
                now - max(self._waiting.since, self._swinging_at) >= SETTLED_FOR:
            self._next_action(now)

    def _set_down_failure(self, job, sighting):
        """Return why the part's last set-down went wrong, seen at rest; None: it is fed."""
        if not job.final:
            return f'expected pose {job.expected_pose}, saw {sighting.stable_pose_id}'
        return self._final_outcome(sighting).failure

    def _final_outcome(self, sighting):
        """Return the part seen at rest against its type's target, up to its symmetry."""
        target, yaw = self.targets[sighting.part_type]
        return final_set_down(self.symmetries[sighting.part_type],
                              self.parts[sighting.part_type].poses, sighting.rotation,
                              sighting.stable_pose_id, target, yaw,
                              self.settings.tilt_tolerance, self.settings.yaw_tolerance)

    def _hand_off(self, job):
        """
        Move the arm on to the next part while the camera confirms this one.

        The next part's jaws close only once it has (AwaitVerified): on a failed set-down
        the arm comes back, and the output place must be free.
        """
        self.verifying = job
        self.job = None
        self._queue = []
        self._waiting = None
        self.ledger.set_in_hand(None)   # set down and released: found at rest after a restart

    def _check_verifying(self, now):
        """
        Give the part set down at the output its outcome once the camera sees it at rest.

        A failed set-down takes the arm back from the next part (not yet grasped).
        """
        job = self.verifying
        seen = self.sightings.get(job.instance_id)
        if seen is None or seen[0] < job.since or not seen[1].at_rest:
            if self.camera.watched(now, job.since) > self.settings.rest_timeout:
                self._finish(RECIRCULATED, 'part lost: not seen after the grasp' if seen is None
                             else 'part not seen at rest in time', job=job)
            return
        failure = self._set_down_failure(job, seen[1])
        if failure is None:
            self._finish(FED, '', job=job)
            return
        if isinstance(self._waiting, _AwaitCommands):
            return   # the next part's approach is under way: take the arm back once it stops
        displaced = self.job
        if displaced is not None:
            # Its jaws have not closed (the confirmation wait): it is taken on again later.
            # Its grasp is not counted if it had begun (it may still have been planning).
            if displaced.expected_pose is not None:
                displaced.record.grasps = max(displaced.record.grasps - 1, 0)
            self.log.info(f'part {displaced.instance_id}: put back for part '
                          f'{job.instance_id}')
        self.verifying = None
        self.job = job
        self._queue = []
        self._waiting = None
        self._set_down_went_wrong(seen[1], failure, now)

    def _set_down_went_wrong(self, sighting, failure, now):
        """
        Handle the part being fed seen at rest, not as its last set-down should have left it.

        In the target pose but off the target yaw it is turned by a transfer (pick, turn
        about the vertical, place), up to max_yaw_corrections times, not counted as a failed
        attempt; anything else is one.
        """
        job = self.job
        if job.final and self._final_outcome(sighting).correctable and \
                job.record.yaw_corrections < self.settings.max_yaw_corrections:
            job.record.yaw_corrections += 1
            self.log.info(f'part {job.instance_id}: {failure}; turning it by a transfer (yaw '
                          f'correction {job.record.yaw_corrections})')
            job.plan, job.step = (), 0   # no pivot grasp: a transfer (_start_grasp)
            self._start_grasp(sighting, now)
            return
        self._grasp_failed(now, failure)

    # -- plans -------------------------------------------------------------------------------
    def _plan_key(self, part_type, start_pose_id, target, yaw):
        settings = self.settings
        return (part_type, int(start_pose_id), int(target), float(yaw), float(settings.mu),
                int(settings.max_steps), bool(settings.allow_capturing))

    def _request_plan(self, sighting, now):
        """
        Start the part's plan: from the cache, else ask the planner.

        The cache is grasp_preparation.PlanCache.
        """
        job = self.job
        settings = self.settings
        target, yaw = self.targets[job.part_type]
        key = self._plan_key(job.part_type, sighting.stable_pose_id, target, yaw)
        cached = self._plans.get(key, now, settings.plan_cache_time)
        if cached is not None:
            self._begin_plan(cached, sighting, now)
            return
        if not self._planner_ready():
            self.awaiting_planner = True
            if now - job.since > settings.rest_timeout:
                self.awaiting_planner = False
                self._finish(RECIRCULATED, 'planner unavailable', code='PLANNER_UNAVAILABLE')
            return
        self.awaiting_planner = False
        self._plan_token += 1
        request = PlanRequest(self._plan_token, job.part_type, sighting.quaternion, target,
                              yaw, float(settings.mu), int(settings.max_steps),
                              bool(settings.allow_capturing))
        self.phase = 'PLANNING'
        job.planning = (request, self._wall(), sighting)
        self.commands.append(request)

    def _begin_plan(self, steps, sighting, now):
        job = self.job
        job.plan = steps
        job.step = 0
        self._start_grasp(sighting, now)

    def _start_grasp(self, sighting, now):
        """Queue the actions of the current plan step (or a transfer if none is left)."""
        job = self.job
        resting = self._final_outcome(sighting).check.pose_id \
            if job.step >= len(job.plan) else None
        neighbours = [other for other in self._on_table(now)
                      if other.instance_id != job.instance_id]
        prepared = self.grasps.prepare(sighting, job.plan, job.step, resting,
                                       self.targets[job.part_type], self.settings,
                                       self._jaw_yaw, neighbours)
        if isinstance(prepared, GraspRefused):
            self._finish(RECIRCULATED, prepared.reason, code=prepared.code)
            return
        self._queue = list(prepared.actions)
        self._settled_speed = prepared.settled_speed
        self.ledger.set_in_hand(job.instance_id)
        job.expected_pose = prepared.expected_pose
        job.final = prepared.final
        job.record.grasps += 1
        job.since = now

    def _on_table(self, now):
        """Return the sightings of the parts seen in the last second, without an outcome."""
        records = self.ledger.records
        return [sighting for instance_id, (seen, sighting) in self.sightings.items()
                if now - seen < SEEN_RECENTLY and
                (instance_id not in records or records[instance_id].outcome is None)]

    # -- actions -----------------------------------------------------------------------------
    def _next_action(self, now):
        """Start the next action of the grasp, if any, once the awaited step is done."""
        self._waiting = None
        if self._queue:
            self._run_action(self._queue.pop(0), now)

    def _run_action(self, action, now):
        self.phase = action.phase
        # Only sightings after the last action began tell where the part is now: while it
        # is held the camera does not report it.
        self.job.since = now
        if isinstance(action, Settle):
            self._waiting = _AwaitSettle(now, now + action.duration)
        elif isinstance(action, AwaitVerified):
            if self.verifying is not None:
                self._waiting = _AwaitConfirmation()
            else:
                self._next_action(now)
        elif isinstance(action, Together):
            self._waiting = _AwaitCommands({self._send(a, now) for a in action.actions},
                                           now + MOTION_TIMEOUT)
        else:
            self._waiting = _AwaitCommands({self._send(action, now)}, now + MOTION_TIMEOUT)
        refused = self.motion.take_refusal()
        if refused is not None and self._waiting is not None:
            # An arm goal out of reach: nothing was sent, the command has failed.
            self.command_result(now, refused[0], False, refused[1])

    def _send(self, action, now):
        key = self.motion.send(action, now)
        if isinstance(action, CloseJaws):
            self.job.close_command = key
        return key

    def _grasp_failed(self, now, reason, release=None):
        """
        Count a failed attempt; re-plan from the next sighting, or recirculate.

        ``release``: open the jaws and take the arm clear first (default: if the grasp
        sequence was under way).
        """
        job = self.job
        job.record.attempts += 1
        self.ledger.update(job.record)
        self.log.warning(f'part {job.instance_id}: {reason} (attempt {job.record.attempts})')
        release = bool(self._queue) if release is None else release
        self._queue = release_actions(self.gripper.max_opening, self._safe_point(),
                                      self.settings.speed_scale) if release else []
        job.plan, job.expected_pose, job.step, job.final = None, None, 0, False
        job.off_belt = False   # until it is seen again: it may have fallen back on the belt
        job.since = now
        if job.record.attempts >= self.settings.max_attempts:
            self._give_up(f'{job.record.attempts} failed attempts; last: {reason}',
                          'GRASP_LOST')

    def _give_up(self, reason, code):
        """Recirculate the part being fed once the arm is clear (not in the belt's way)."""
        if self._queue:
            self.job.give_up = (reason, code)
        else:
            self._finish(RECIRCULATED, reason, code=code)

    def _safe_point(self):
        return np.array([self.settings.place_x, self.settings.place_y, 0.15])

    # -- outcomes ----------------------------------------------------------------------------
    def _finish(self, outcome, reason, code=None, job=None, remove=True):
        """
        Record the part's one outcome, give its event, take it out of the cell.

        The part is the one being fed, or ``job`` (the one awaiting confirmation at the
        output, or the one in hand).
        """
        job = self.job if job is None else job
        now = self._now
        if self.ledger.finish(job.instance_id, outcome, reason, now):
            target, _ = self.targets.get(job.part_type, (0, 0.0))
            seen = self.sightings.get(job.instance_id)
            self.commands.append(PartEnded(
                job.instance_id, job.part_type, outcome,
                code if code is not None else ('SUCCESS' if outcome == FED else
                                               'FEEDER_INTERNAL_ERROR'),
                reason, target, seen[1].stable_pose_id if seen else NOT_AT_REST,
                job.record.grasps, now - job.record.arrived, remove))
            self.log.info(f'part {job.instance_id} ({job.part_type}): {outcome}'
                          f'{": " + reason if reason else ""}')
        self.sightings.pop(job.instance_id, None)
        if job is self.verifying:
            self.verifying = None
            return
        self.job = None
        self._queue = []
        self._waiting = None
        self.awaiting_planner = False
        self.ledger.set_in_hand(None)

    def _close_unhandled(self, record, reason, now, code='NO_DETECTION', remove=False):
        """Recirculate a part that no job holds, with its event."""
        if self.ledger.finish(record.instance_id, RECIRCULATED, reason, now):
            self.commands.append(PartEnded(record.instance_id, record.part_type, RECIRCULATED,
                                           code, reason, 0, NOT_AT_REST, record.grasps,
                                           now - record.arrived, remove))
        self.sightings.pop(record.instance_id, None)

    def _account_vanished(self, now):
        """Recirculate the parts not handled that the camera has lost for VANISHED_AFTER s."""
        handled = {job.instance_id for job in (self.job, self.verifying,
                                               self._in_hand_at_restart) if job is not None}
        for record in self.ledger.open_parts():
            if record.instance_id in handled:
                continue
            seen = self.sightings.get(record.instance_id)
            if self.camera.watched(now, seen[0] if seen else -math.inf) > VANISHED_AFTER:
                self._close_unhandled(record, 'passed the pick zone unfed', now)
