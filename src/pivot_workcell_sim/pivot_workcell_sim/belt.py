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
The conveyor belt: a treadmill box whose top moves parts at a set speed along +x.

Per pybullet.md section 3: a static box would spin parts resting on it, so the belt is a
convex-hull mesh with SAT contact features (3-4 contact points per face); each step its pose
is reset (which also zeroes its velocity) and its velocity set again, so parts in contact are
carried at exactly the belt speed while the belt itself never moves.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
import pybullet

from .part_body import hull_shape

__all__ = ['BeltConfig', 'Belt', 'BeltWatchdog', 'SAT_FEATURES']

SAT_FEATURES = 4096   # GEOM_INITIALIZE_SAT_FEATURES, not exported in pybullet 3.2.7


@dataclass(frozen=True)
class BeltConfig:
    """Belt geometry (world frame, metres): its top surface is the plane z = 0."""

    x_start: float = -0.3
    x_end: float = 0.8            # parts whose COG passes this fall into recirculation
    y_min: float = -0.1
    y_max: float = 0.1
    thickness: float = 0.05       # thick against tunnelling (pybullet.md section 4)
    friction: float = 0.8


class BeltWatchdog:
    """
    The conveyor drive's command watchdog: no speed command for ``timeout`` s stops the belt.

    As a conveyor's drive controller does with a lost fieldbus master: the cell's controller
    (the executor) commands the speed at its loop rate, and when it stops commanding (it
    crashed, restarted, or lost the network), parts must not ride on past the pick zone and
    off the belt's end unattended. The watchdog is armed by the first command (before it, the
    initial speed runs, as in a cell without a controller); the next command after a stop
    runs the belt again. ``timeout`` 0 turns it off. Times are sim time [s].
    """

    def __init__(self, timeout: float):
        if not (math.isfinite(timeout) and timeout >= 0.0):
            raise ValueError(f'belt watchdog timeout must be finite and >= 0, got {timeout}')
        self.timeout = float(timeout)
        self.commanded_at: Optional[float] = None   # sim time of the last command

    def command(self, now: float):
        """Note a speed command received at ``now``."""
        self.commanded_at = now

    def expired(self, now: float) -> bool:
        """Tell whether the commands have stopped for longer than the timeout."""
        return self.timeout > 0.0 and self.commanded_at is not None and \
            now - self.commanded_at > self.timeout


class Belt:
    """A treadmill belt; ``speed`` [m/s] along +x is set by the cell's controller."""

    def __init__(self, client, config: BeltConfig = BeltConfig()):
        self.client = client
        self.config = config
        self.speed = 0.0
        half = np.array([(config.x_end - config.x_start) / 2, (config.y_max - config.y_min) / 2,
                         config.thickness / 2])
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                            for sz in (-1, 1)]) * half
        shape = hull_shape(client, corners, SAT_FEATURES)
        self.home = [(config.x_start + config.x_end) / 2, (config.y_min + config.y_max) / 2,
                     -config.thickness / 2]
        self.body = pybullet.createMultiBody(0, shape, basePosition=self.home,
                                             physicsClientId=client)
        pybullet.changeDynamics(self.body, -1, lateralFriction=config.friction,
                                collisionMargin=1e-4, physicsClientId=client)

    def before_step(self):
        """Rewind the treadmill and give it the belt speed for the coming step."""
        pybullet.resetBasePositionAndOrientation(self.body, self.home, [0, 0, 0, 1],
                                                 physicsClientId=self.client)
        pybullet.resetBaseVelocity(self.body, [self.speed, 0.0, 0.0], [0.0, 0.0, 0.0],
                                   physicsClientId=self.client)

    def on_belt(self, point) -> bool:
        c = self.config
        return bool(c.x_start <= point[0] <= c.x_end and c.y_min <= point[1] <= c.y_max)

    def past_end(self, point) -> bool:
        return bool(point[0] > self.config.x_end)
