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
The cell's health, ROS-free.

What each node reports on /diagnostics, and when the executor is in FAULT. The nodes turn a
NodeHealth into a diagnostic_msgs/DiagnosticStatus (ros_support.diagnostic_array); the
levels are diagnostic_msgs' own values.

Rates and ages are measured on the wall clock (time.monotonic): a stopped sim clock must not
stop the watch over it.
"""

from collections import deque
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

__all__ = ['OK', 'WARN', 'ERROR', 'DIAGNOSTICS_PERIOD', 'NodeHealth', 'RateMeter',
           'dependency_faults', 'executor_health', 'managed_health', 'planner_health',
           'sensor_health', 'sim_health']

OK, WARN, ERROR = 0, 1, 2    # diagnostic_msgs/DiagnosticStatus levels
DIAGNOSTICS_PERIOD = 1.0     # [s of wall time] between two DiagnosticArrays of a node


@dataclass(frozen=True)
class NodeHealth:
    """One node's status: level (OK, WARN or ERROR), a one-line message, key-value pairs."""

    level: int
    message: str
    values: Tuple[Tuple[str, str], ...] = ()


def _values(**values) -> Tuple[Tuple[str, str], ...]:
    return tuple((key, f'{value:.3g}' if isinstance(value, float) else str(value))
                 for key, value in values.items())


class RateMeter:
    """Events per second over the last ``window`` seconds (of whatever clock ``now`` is)."""

    def __init__(self, window: float = 5.0):
        if not window > 0.0:
            raise ValueError(f'window must be > 0, got {window!r}')
        self.window = float(window)
        self._times = deque()

    def tick(self, now: float):
        """Record one event at ``now``."""
        self._times.append(float(now))
        self._drop(now)

    def rate(self, now: float) -> float:
        """[1/s] events in the window ending at ``now`` over the window's length."""
        self._drop(now)
        return len(self._times) / self.window

    def _drop(self, now):
        while self._times and self._times[0] < now - self.window:
            self._times.popleft()


def dependency_faults(now: float, started_at: float, heard_at: Dict[str, Optional[float]],
                      timeout: float, planner_ready: bool) -> Tuple[str, ...]:
    """
    Return why the executor cannot feed: one reason per missing or stuck dependency.

    Empty when nothing is missing.

    ``heard_at`` maps each input ('clock', 'joint_states', 'part_detections') to the wall
    time it last arrived (None: never). An input not heard for ``timeout`` s (counted from
    ``started_at`` if never heard) is a fault, and so is the planner's service being absent
    that long after the start.
    """
    faults = []
    for name, heard in heard_at.items():
        silent = now - (started_at if heard is None else heard)
        if silent > timeout:
            what = 'camera silent: no part_detections' if name == 'part_detections' else \
                f'no {name}'
            faults.append(f'{what} for {silent:.1f} s' + (' (never heard)' if heard is None
                                                          else ''))
    if not planner_ready and now - started_at > timeout:
        faults.append('planner service plan_reorientation absent')
    return tuple(faults)


def executor_health(faults: Sequence[str], phase: str, feeding: bool, parts_in_flight: int,
                    fed: int, recirculated: int, failed: int, camera_rate: float,
                    joint_states_rate: float, last_fault: str) -> NodeHealth:
    """
    Return the executor's health: ERROR with the faults while there are any, else OK.

    WARN: feeding but the camera is slow, under 1 frame per second.
    """
    values = _values(phase=phase, feeding=feeding, parts_in_flight=parts_in_flight, fed=fed,
                     recirculated=recirculated, failed=failed,
                     camera_frame_rate=float(camera_rate),
                     joint_states_rate=float(joint_states_rate),
                     last_fault=last_fault or 'none')
    if faults:
        return NodeHealth(ERROR, 'FAULT: ' + '; '.join(faults), values)
    if feeding and camera_rate < 1.0:
        return NodeHealth(WARN, f'camera slow: {camera_rate:.2f} frames/s', values)
    return NodeHealth(OK, f'{"feeding" if feeding else "idle"}, {parts_in_flight} parts in '
                          f'flight', values)


def planner_health(prepared: Sequence[str], failed: Dict[str, str], part_count: int,
                   request_rate: float) -> NodeHealth:
    """
    Return the planner's health: OK once every part type is prepared.

    WARN while some are still being prepared; ERROR if a part failed to load (``failed``: part
    type -> reason) or the library is empty.
    """
    values = _values(parts=part_count, prepared=len(prepared),
                     prepared_parts=', '.join(prepared) or 'none',
                     failed_parts=', '.join(sorted(failed)) or 'none',
                     plan_requests_rate=float(request_rate))
    if part_count == 0:
        return NodeHealth(ERROR, 'the parts library is empty', values)
    if failed:
        return NodeHealth(ERROR, '; '.join(f'{part}: {reason}' for part, reason in
                                           sorted(failed.items())), values)
    if len(prepared) < part_count:
        return NodeHealth(WARN, f'preparing parts: {len(prepared)} of {part_count} ready',
                          values)
    return NodeHealth(OK, f'{part_count} parts prepared', values)


def sensor_health(frame_rate: float, nominal_rate: float, truth_age: Optional[float],
                  timeout: float) -> NodeHealth:
    """
    Return the camera's health.

    ERROR without ground truth for ``timeout`` s (or never), WARN below half its nominal frame
    rate [frames per s of sim time], else OK.
    """
    values = _values(frame_rate=float(frame_rate), nominal_rate=float(nominal_rate),
                     truth_age='never' if truth_age is None else float(truth_age))
    if truth_age is None or truth_age > timeout:
        return NodeHealth(ERROR, 'no part_states from the sim' + (
            '' if truth_age is None else f' for {truth_age:.1f} s'), values)
    if frame_rate < 0.5 * nominal_rate:
        return NodeHealth(WARN, f'frame rate {frame_rate:.1f} Hz of {nominal_rate:.1f} Hz',
                          values)
    return NodeHealth(OK, f'{frame_rate:.1f} frames/s', values)


def sim_health(real_time_factor: float, wanted_factor: float, parts: int,
               sim_time: float) -> NodeHealth:
    """
    Return the sim's health.

    WARN when a wanted real-time factor (> 0) is missed by more than 20 %, else OK; the achieved
    factor, parts and sim time as values.
    """
    values = _values(real_time_factor=float(real_time_factor),
                     wanted_real_time_factor=float(wanted_factor) if wanted_factor > 0 else
                     'as fast as possible', parts=parts, sim_time=float(sim_time))
    if wanted_factor > 0 and real_time_factor < 0.8 * wanted_factor:
        return NodeHealth(WARN, f'real-time factor {real_time_factor:.2f} below the wanted '
                                f'{wanted_factor:.2f}', values)
    return NodeHealth(OK, f'real-time factor {real_time_factor:.2f}, {parts} parts', values)


def managed_health(state: str, active_health, configure_failure: str = '',
                   inactive_values: Tuple[Tuple[str, str], ...] = ()) -> NodeHealth:
    """
    Return a managed node's status in lifecycle state ``state`` (its label).

    Every report carries the state as the value lifecycle_state. Active: ``active_health()``,
    the node's own rules.
    Otherwise the node does not feed on purpose, which is OK, except after a failed configure
    (ERROR with ``configure_failure``, the reason); an inactive node adds
    ``inactive_values`` (what it keeps: the ledger's counts, the world's parts).
    """
    values = (('lifecycle_state', state),)
    if state == 'active':
        health = active_health()
        return NodeHealth(health.level, health.message, health.values + values)
    if state == 'unconfigured' and configure_failure:
        return NodeHealth(ERROR, f'unconfigured: configure failed: {configure_failure}',
                          values + (('configure_failure', configure_failure),))
    message = {'unconfigured': 'unconfigured: waiting for configure',
               'inactive': 'inactive: configured, feeding paused',
               'finalized': 'finalized: shut down'}.get(state, f'{state}: in transition')
    return NodeHealth(OK, message, values + tuple(inactive_values))
