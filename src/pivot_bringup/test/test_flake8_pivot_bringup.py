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

from pathlib import Path

from ament_flake8.main import main_with_errors
from lint_exclusions import pending_files
import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    # ament_flake8 looks for AMENT_IGNORE markers under the cwd: make it the package's.
    monkeypatch.chdir(PACKAGE_DIR)
    # One process: flake8's pool forks this process, whose threads (rclpy, BLAS) may hold
    # locks the children then wait on forever, or crash them.
    monkeypatch.setattr('multiprocessing.cpu_count', lambda: 1)
    excluded = pending_files(PACKAGE_DIR)
    rc, errors = main_with_errors(
        argv=[str(PACKAGE_DIR)] + (['--exclude', *excluded] if excluded else []))
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
