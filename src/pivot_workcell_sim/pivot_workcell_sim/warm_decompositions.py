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
Fill the decomposition cache for a parts library ahead of the first spawn.

``python -m pivot_workcell_sim.warm_decompositions PARTS_DIR``.
"""

import sys

from .convex_decomposition import warm_cache


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m pivot_workcell_sim.warm_decompositions PARTS_DIR',
              file=sys.stderr)
        return 2
    for summary in warm_cache(argv[0]):
        print(summary)
    return 0


if __name__ == '__main__':
    sys.exit(main())
