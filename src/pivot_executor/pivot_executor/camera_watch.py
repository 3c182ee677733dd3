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
The camera's watch, ROS-free: whether detections come, and how long the camera has watched.

While the camera is silent the belt holds (parts it carried unseen would pass the pick zone
and the belt's end) and no wait for a sighting runs out; a wait starts again when it is back.
A blind camera counts as silent: empty frames while parts lay in its view (blind), for up to
BLIND_LIMIT; after that the parts are taken as gone and the empty frames as the truth.
"""

import math

__all__ = ['CameraWatch', 'BLIND_LIMIT']

BLIND_LIMIT = 10.0   # [s of sim time] empty frames are taken as a blind camera this long


class CameraWatch:
    """Detection frames heard, against a timeout [s of sim time] (CellSettings.camera_timeout)."""

    def __init__(self, timeout, log):
        self.timeout = timeout
        self.log = log
        self._heard_at = None           # last accepted detection frame
        self._back_at = -math.inf       # when detections last came back after a silence
        self._lost_at = None            # since when the camera is silent, while it is
        self._blind_since = None        # the first of the empty frames while parts lay in view

    @property
    def heard_at(self):
        """Return the sim time of the last accepted frame [s] (None: none yet)."""
        return self._heard_at

    def live(self, now) -> bool:
        """Tell whether a frame came within the timeout."""
        return self._heard_at is not None and now - self._heard_at <= self.timeout

    def watched(self, now, since) -> float:
        """
        Return how long the camera has watched since ``since`` [s].

        0 while it is silent; from its return if it was silent since then.
        """
        if not self.live(now):
            return 0.0
        return now - max(since, self._back_at)

    def blind(self, now, expected):
        """
        Take note of an empty frame at ``now`` while ``expected`` parts lay in the last view.

        The frame is not taken as heard (the belt holds, waits pause) unless the camera has
        been blind for longer than BLIND_LIMIT.
        """
        if self._blind_since is None:
            self._blind_since = now
            self.log.warning(f'an empty detection frame while {expected} part(s) lay in view: '
                             f'the camera is blind? (taken as silent for up to '
                             f'{BLIND_LIMIT:g} s)')
        elif now - self._blind_since > BLIND_LIMIT:
            self.heard(now)

    def heard(self, now):
        """Take note of a frame at ``now``."""
        self._blind_since = None
        if self._lost_at is not None:
            self.log.info(f'detections back after {now - self._lost_at:.1f} s: the belt '
                          f'resumes')
            self._lost_at = None
        if not self.live(now):
            self._back_at = now
        self._heard_at = now

    def check(self, now):
        """Log the moment the camera falls silent (once per silence)."""
        if self._heard_at is not None and self._lost_at is None and not self.live(now):
            self._lost_at = self._heard_at
            self.log.warning(f'no detections for {now - self._heard_at:.1f} s (the pose sensor '
                             f'is down?): the belt holds')
