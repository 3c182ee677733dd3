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
pivot-feeder-ctl: the line supervisor's command line over the cell's services.

  pivot-feeder-ctl [--namespace NS] parts
  pivot-feeder-ctl [--namespace NS] target PART POSE [--yaw RAD]
  pivot-feeder-ctl [--namespace NS] start | stop | reset
  pivot-feeder-ctl [--namespace NS] stats
  pivot-feeder-ctl [--namespace NS] matrix PART [--mu MU]
  pivot-feeder-ctl [--namespace NS] lifecycle NODE configure|activate|deactivate|cleanup|
                                                   shutdown|get

The lifecycle command drives a managed node (workcell_sim, pose_sensor, executor) through
lifecycle_msgs/srv/ChangeState on NODE/change_state and prints the state it is in after
(GetState on NODE/get_state); a refused transition prints the state it stayed in and exits 1.

What each command prints is a pure function of the response (``parts_text``, ``target_text``,
``feeding_text``, ``statistics_text``, ``matrix_text``; an error status: ``checked``, which
raises with ``status_error``'s line), so the printing is tested on hand-built messages
without a cell; a failing call prints that one line to stderr and exits 1.
"""

import argparse
import sys
import threading

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
from pivot_msgs.msg import Status, TransitionMatrix
from pivot_msgs.srv import (FeederControl, GetStatistics, GetTransitionMatrix, ListParts,
                            SetTargetPose)
import rclpy
from rclpy.executors import SingleThreadedExecutor

from .message_conversions import STATUS_NAMES

TIMEOUT = 30.0
# The lifecycle command's transitions; shutdown is the one of the node's current state.
TRANSITIONS = {
    'configure': Transition.TRANSITION_CONFIGURE,
    'activate': Transition.TRANSITION_ACTIVATE,
    'deactivate': Transition.TRANSITION_DEACTIVATE,
    'cleanup': Transition.TRANSITION_CLEANUP,
}
SHUTDOWN_FROM = {
    'unconfigured': Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
    'inactive': Transition.TRANSITION_INACTIVE_SHUTDOWN,
    'active': Transition.TRANSITION_ACTIVE_SHUTDOWN,
}


class SupervisorError(RuntimeError):
    """A service did not answer, or answered with an error status."""


def status_name(code: int) -> str:
    """Return the name of a pivot_msgs/Status code (101: 'UNKNOWN_PART'), or 'unknown code'."""
    return STATUS_NAMES.get(code, 'unknown code')


def status_error(name: str, status) -> str:
    """Return the one line an error ``status`` (pivot_msgs/Status) of service ``name`` prints."""
    return f'{name}: {status.message or "no message"} (status {status.code} ' \
        f'{status_name(status.code)})'


def checked(name: str, response):
    """Return ``response`` of service ``name`` if its status is SUCCESS; else SupervisorError."""
    if response.status.code != Status.SUCCESS:
        raise SupervisorError(status_error(name, response.status))
    return response


class Supervisor:
    """Service clients spun by a background executor."""

    def __init__(self, namespace):
        rclpy.init()
        self.node = rclpy.create_node('pivot_feeder_ctl', namespace=namespace)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def call(self, kind, name, timeout=TIMEOUT, **fields):
        client = self.node.create_client(kind, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise SupervisorError(f'service {self.node.get_namespace().rstrip("/")}/{name} '
                                  f'is not available')
        response = client.call(kind.Request(**fields), timeout_sec=timeout)
        if response is None:
            raise SupervisorError(f'service {name} did not answer within {timeout:.0f} s')
        return checked(name, response)

    def _request(self, kind, name, timeout, **fields):
        """Call a service without a Status field (lifecycle_msgs); return its response."""
        client = self.node.create_client(kind, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise SupervisorError(f'service {self.node.get_namespace().rstrip("/")}/{name} '
                                  f'is not available (is the node managed, and running?)')
        response = client.call(kind.Request(**fields), timeout_sec=timeout)
        if response is None:
            raise SupervisorError(f'service {name} did not answer within {timeout:.0f} s')
        return response

    def lifecycle_state(self, node, timeout=TIMEOUT):
        """Return the managed node's current state label (GetState)."""
        return self._request(GetState, f'{node}/get_state', timeout).current_state.label

    def lifecycle(self, node, command, timeout=TIMEOUT):
        """
        Run one transition (or 'get') and return the state after it.

        A refused transition raises SupervisorError naming the state the node is in.
        """
        state = self.lifecycle_state(node, timeout)
        if command == 'get':
            return state
        transition = SHUTDOWN_FROM.get(state) if command == 'shutdown' else \
            TRANSITIONS[command]
        if transition is None:
            raise SupervisorError(f'{node}: cannot shut down from state {state}')
        response = self._request(ChangeState, f'{node}/change_state', timeout,
                                 transition=Transition(id=transition))
        after = self.lifecycle_state(node, timeout)
        if not response.success:
            available = self._request(GetAvailableTransitions,
                                      f'{node}/get_available_transitions', timeout)
            labels = sorted({t.transition.label for t in available.available_transitions})
            raise SupervisorError(f'{node}: {command} refused or failed in state {state}; '
                                  f'the node is {after} (its log has the reason; from '
                                  f'{after}: {", ".join(labels) or "none"})')
        return after

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.try_shutdown()


def _parser():
    parser = argparse.ArgumentParser(prog='pivot-feeder-ctl',
                                     description='Line supervisor of a pivot-grasp feeding cell')
    parser.add_argument('--namespace', default='/', help='the cell\'s namespace')
    commands = parser.add_subparsers(dest='command', required=True)
    commands.add_parser('parts', help='the part types of the planner\'s library')
    target = commands.add_parser('target', help='the stable pose and yaw a part type is fed in')
    target.add_argument('part')
    target.add_argument('pose', type=int)
    target.add_argument('--yaw', type=float, default=0.0, help='final yaw [rad]')
    for name in ('start', 'stop', 'reset'):
        commands.add_parser(name, help=f'{name} feeding' if name != 'reset' else
                            'reset the statistics')
    commands.add_parser('stats', help='the cell\'s statistics')
    matrix = commands.add_parser('matrix', help='the transition matrix of a part')
    matrix.add_argument('part')
    matrix.add_argument('--mu', type=float, default=0.0, help='friction; 0: the part\'s')
    lifecycle = commands.add_parser('lifecycle', help='drive a managed node\'s lifecycle')
    lifecycle.add_argument('node', help='the node\'s name in the namespace: workcell_sim, '
                                        'pose_sensor, executor')
    lifecycle.add_argument('transition', choices=(*TRANSITIONS, 'shutdown', 'get'))
    return parser


def parts_text(parts) -> str:
    """Return the part types (pivot_msgs/PartInfo), one line each."""
    if not parts:
        return 'no part types in the planner\'s library'
    lines = []
    for part in parts:
        state = f'{part.n_stable_poses} stable poses, {part.mass * 1000:.0f} g' \
            if part.loaded else f'not loaded: {part.status.message}'
        lines.append(f'{part.part_id:20s} mu {part.mu:<5g} target '
                     f'{part.default_target_pose_id}  {state}')
    return '\n'.join(lines)


def target_text(part: str, pose: int, yaw: float) -> str:
    return f'{part}: fed into stable pose {pose}, yaw {yaw:g} rad'


def feeding_text(feeding: bool) -> str:
    return f'feeding: {"on" if feeding else "off"}'


def statistics_text(s) -> str:
    """
    Return the cell's statistics (pivot_msgs/FeederStatistics) as printed lines.

    Grasps per part are per part that left the pick zone (fed or recirculated).
    """
    if len(s.recirculation_reasons) != len(s.recirculation_counts):
        raise SupervisorError(f'get_statistics: {len(s.recirculation_reasons)} recirculation '
                              f'reasons but {len(s.recirculation_counts)} counts')
    lines = [f'arrived {s.arrived}, fed {s.fed}, recirculated {s.recirculated}, '
             f'failed {s.failed}',
             f'grasps {s.grasps} ({s.grasps / max(1, s.fed + s.recirculated):.2f} per '
             f'part), {s.parts_per_minute:.1f} parts/min (sim time), real-time factor '
             f'{s.real_time_factor:.1f}']
    lines += [f'  recirculated {count}: {reason}'
              for reason, count in zip(s.recirculation_reasons, s.recirculation_counts)]
    return '\n'.join(lines)


def matrix_text(matrix) -> str:
    """
    Return the transition matrix (pivot_msgs/TransitionMatrix) as printed lines.

    Required friction per pair, and the fewest grasps from each pose to each other.
    """
    m = matrix.m
    if len(matrix.entries) != m * m or len(matrix.plan_lengths) != m * m:
        raise SupervisorError(f'get_transition_matrix: {m} stable poses need {m * m} entries '
                              f'and plan lengths, got {len(matrix.entries)} and '
                              f'{len(matrix.plan_lengths)}')
    lines = [f'{matrix.part_id}: {m} stable poses, mu = {matrix.mu:g} (required friction; '
             f'- no single grasp; * infeasible)',
             'from\\to ' + ''.join(f'{j:>8}' for j in range(m))]
    for i in range(m):
        cells = []
        for j in range(m):
            entry = matrix.entries[i * m + j]
            if i == j:
                cells.append(f'{".":>8}')
            elif not entry.accessible:
                cells.append(f'{"-":>8}')
            else:
                cells.append(f'{entry.required_mu:7.3f}{" " if entry.feasible else "*"}')
        lines.append(f'{i:>7} ' + ''.join(cells))
    lines.append('fewest grasps: ' + '; '.join(
        f'{i}->{j}: {"x" if v == TransitionMatrix.UNREACHABLE else v}'
        for k, v in enumerate(matrix.plan_lengths) for i, j in [divmod(k, m)] if i != j))
    return '\n'.join(lines)


def run(argv=None):
    args = _parser().parse_args(argv)
    supervisor = Supervisor(args.namespace)
    try:
        if args.command == 'parts':
            print(parts_text(supervisor.call(ListParts, 'list_parts').parts))
        elif args.command == 'target':
            supervisor.call(SetTargetPose, 'set_target_pose', part_type=args.part,
                            target_pose_id=args.pose, target_yaw=args.yaw)
            print(target_text(args.part, args.pose, args.yaw))
        elif args.command in ('start', 'stop', 'reset'):
            command = {'start': FeederControl.Request.START, 'stop': FeederControl.Request.STOP,
                       'reset': FeederControl.Request.RESET_STATISTICS}[args.command]
            response = supervisor.call(FeederControl, 'feeder_control', command=command)
            print(feeding_text(response.feeding))
        elif args.command == 'stats':
            print(statistics_text(supervisor.call(GetStatistics, 'get_statistics').statistics))
        elif args.command == 'matrix':
            print(matrix_text(supervisor.call(GetTransitionMatrix, 'get_transition_matrix',
                                              timeout=120.0, part_id=args.part,
                                              mu=args.mu).matrix))
        elif args.command == 'lifecycle':
            state = supervisor.lifecycle(args.node, args.transition)
            print(f'{args.node}: {state}')
        return 0
    finally:
        supervisor.close()


def main(argv=None):
    """Console entry point: a failing call prints one line and exits 1."""
    try:
        return run(argv)
    except SupervisorError as error:
        print(f'pivot-feeder-ctl: {error}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
