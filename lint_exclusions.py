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
The files the lint tests leave out for now: the one list they all read.

Each package's test/test_flake8.py and test/test_pep257.py, and test/test_license_headers.py,
skip the files matched here. They are the files other branches of issue 18 were editing while
the lint branch fixed the rest: linting them in parallel would have made every merge conflict.
Once those branches are merged and the files are linted (and given the license header), empty
PENDING; the tests then check every file.
"""

from fnmatch import fnmatchcase
from pathlib import Path

WORKSPACE = Path(__file__).resolve().parent

# Paths relative to the workspace root (fnmatch patterns: '*' matches any characters).
PENDING = ()


def is_pending(path):
    """Tell whether the file at ``path`` (absolute, or relative to the cwd) is in PENDING."""
    relative = Path(path).resolve().relative_to(WORKSPACE).as_posix()
    return any(fnmatchcase(relative, pattern) for pattern in PENDING)


def pending_files(directory):
    """Return the absolute paths of the .py files under ``directory`` that PENDING matches."""
    return sorted(str(path) for path in Path(directory).resolve().rglob('*.py')
                  if is_pending(path))
