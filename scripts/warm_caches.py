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
Warm the caches a first run would otherwise fill on its hot path.

Run by setup.sh after a build: the planner's numba kernels (compiled once into the installed
package's __pycache__, 6-10 s on first use) and the convex decompositions of the bundled
parts' collision shapes (CoACD, seconds to tens of seconds per non-convex part, cached on
disk per mesh hash).
"""

import os
import sys
import time

from pivot_workcell_sim.convex_decomposition import warm_cache
from pivot_planner.core.gripper import cell_gripper
from pivot_planner.planning_service import PartsLibrary, PlannerSettings
from pivot_planner.ros_support import default_parts_dir


def main():
    parts_dir = default_parts_dir()
    begin = time.perf_counter()
    # The smallest bundled part runs every kernel: tumbling, capture regions, envelope sweep.
    library = PartsLibrary(PlannerSettings(parts_dir=parts_dir, gripper=cell_gripper(),
                                           request_timeout=None))
    library.warm_up('notched_block')
    print(f'[setup] planner kernels compiled ({time.perf_counter() - begin:.1f} s)')
    for summary in warm_cache(parts_dir):
        print(f'[setup] collision shape: {summary}')
    return 0


if __name__ == '__main__':
    os.environ.setdefault('MPLBACKEND', 'Agg')
    sys.exit(main())
