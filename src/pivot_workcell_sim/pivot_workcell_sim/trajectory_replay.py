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
Replay of a joint trajectory as a joint trajectory controller does it (ROS-free).

The controller's setpoint at time t after the trajectory's start is the trajectory linearly
interpolated at t; before the first point's time_from_start it moves linearly from where
the setpoint was when the trajectory arrived; after the last point it holds the last point.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ['TrajectoryReplay']


@dataclass(frozen=True)
class TrajectoryReplay:
    """
    A trajectory to replay from sim time ``start`` [s].

    times : (n,) float, time_from_start, strictly increasing, >= 0 [s]
    positions : (n, m) float, the joints' positions at those times
    """

    times: np.ndarray
    positions: np.ndarray
    start: float

    @classmethod
    def from_points(cls, times, positions, start: float, setpoint) -> 'TrajectoryReplay':
        """
        Return the replay of points (times, positions) from ``start``.

        It begins at the current ``setpoint`` when the first point lies after the start
        (time_from_start > 0).
        """
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        positions = np.asarray(positions, dtype=np.float64).reshape(len(times), -1)
        if times[0] > 0.0:
            times = np.concatenate([[0.0], times])
            positions = np.vstack([np.asarray(setpoint, dtype=np.float64), positions])
        return cls(times, positions, float(start))

    @property
    def duration(self) -> float:
        """Time from the start to the last point [s]."""
        return float(self.times[-1])

    @property
    def end(self) -> float:
        """Sim time of the last point [s]."""
        return self.start + self.duration

    def sample(self, elapsed: float) -> np.ndarray:
        """Return the setpoint ``elapsed`` seconds after the start (clamped to the points)."""
        return np.array([np.interp(elapsed, self.times, column) for column in self.positions.T])
