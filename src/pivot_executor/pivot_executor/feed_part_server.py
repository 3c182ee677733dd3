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
The executor's feed_part action: feed one detected part into a given target.

A goal names a part instance and its target; it is accepted only while the executor is active
and with a target its part type has. The feeding state machine is asked for the part
(``wanted``) and the goal ends with the part's one outcome, or when its part does not come
into the pick zone within rest_timeout.
"""

from pivot_msgs.action import FeedPart
from pivot_msgs.msg import FeederEvent, Status
from rclpy.action import GoalResponse
from rclpy.task import Future

from .feeding import FAILED, FED, RECIRCULATED
from .message_conversions import phase_value
from .validation import target_problem

__all__ = ['FeedPartServer']


class FeedPartServer:
    """
    The goals of the executor's feed_part action, served on its tick.

    ``machine``: returns the executor's FeedingMachine; ``lock``: the executor's lock;
    ``now``: its (monotonic) sim time [s]; ``is_active``: whether it is active (lifecycle).
    """

    def __init__(self, machine, lock, now, is_active, logger, released_reason):
        self._machine, self._lock, self._now = machine, lock, now
        self._is_active, self._logger = is_active, logger
        self.released_reason = released_reason
        self.goals = {}                 # instance id -> (Future, goal handle, sim time given)

    def abort_all(self):
        """Abort every goal still pending (the executor is cleaned up)."""
        for done, goal_handle, _ in self.goals.values():
            if not done.done():
                goal_handle.abort()
                done.set_result('released')

    def check_goal(self, goal):
        """
        Accept a feed_part goal only with a target the part type has, and only while active.

        Accept a feed_part goal only with a target the part type has (a bad one would
        stay the type's target for later parts), and only while active.
        """
        if not self._is_active():
            self._logger.warning(f'feed_part goal for part {goal.instance_id} rejected: the '
                                 f'executor is not active')
            return GoalResponse.REJECT
        with self._lock:
            problem = target_problem(goal.part_type, goal.target_pose_id, goal.target_yaw,
                                     self._machine().pose_counts)
        if problem is not None:
            self._logger.warning(f'feed_part goal for part {goal.instance_id} rejected: '
                                 f'{problem}')
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, goal_handle):
        """
        Feed one detected part into the given target (action); the result once it has ended.

        A coroutine: it waits on a future that the tick sets (serve), so one
        thread serves the action and the feeding loop alike.
        """
        goal = goal_handle.request
        self._logger.info(f'feed_part goal: part {goal.instance_id} ({goal.part_type}) to pose '
                          f'{goal.target_pose_id}')
        done = Future()
        with self._lock:
            machine = self._machine()
            machine.targets[goal.part_type] = (goal.target_pose_id, goal.target_yaw)
            machine.wanted.add(goal.instance_id)
            self.goals[goal.instance_id] = (done, goal_handle, self._now())
        await done
        if done.result() == 'released':   # cleanup aborted it (_release)
            return FeedPart.Result(status=Status(code=Status.CANCELLED,
                                                 message=self.released_reason))
        with self._lock:
            self.goals.pop(goal.instance_id, None)
            machine = self._machine()
            machine.wanted.discard(goal.instance_id)
            record = machine.ledger.records.get(goal.instance_id)
        if done.result() == 'cancelled':
            goal_handle.canceled()
            return FeedPart.Result(status=Status(code=Status.CANCELLED, message='cancelled'))
        if record is None or record.outcome is None:
            goal_handle.abort()
            return FeedPart.Result(status=Status(code=Status.NO_DETECTION,
                                                 message=done.result()))
        goal_handle.succeed()
        outcome = {FED: FeederEvent.FED, RECIRCULATED: FeederEvent.RECIRCULATED,
                   FAILED: FeederEvent.FAILED}[record.outcome]
        return FeedPart.Result(
            status=Status(code=Status.SUCCESS if record.outcome == FED else
                          Status.WRONG_FINAL_POSE, message=record.reason or 'fed'),
            event=FeederEvent(instance_id=record.instance_id, part_type=record.part_type,
                              outcome=outcome, grasps=record.grasps))

    def serve(self, now):
        """
        Give feedback to the goal being fed; end the goals that are over.

        Feedback for the goal whose part is being fed; end cancelled goals, goals whose
        part has its outcome, and goals whose part does not come into the pick zone within
        rest_timeout (it is not in the cell, or lies beyond the pick zone).
        """
        machine = self._machine()
        for instance_id, (done, goal_handle, given) in list(self.goals.items()):
            if done.done():
                continue
            record = machine.ledger.records.get(instance_id)
            job = machine.job
            if goal_handle.is_cancel_requested:
                done.set_result('cancelled')
            elif record is not None and record.outcome is not None:
                done.set_result('ended')
            elif job is not None and job.instance_id == instance_id:
                goal_handle.publish_feedback(FeedPart.Feedback(
                    phase=phase_value(machine.phase), current_step=job.step,
                    total_steps=len(job.plan) if job.plan else 0))
            elif record is None and now - given > machine.settings.rest_timeout:
                done.set_result(f'part {instance_id} did not come into the pick zone in '
                                f'{now - given:.1f} s')
