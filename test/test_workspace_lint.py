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
Run ament_flake8 and ament_pep257 over the workspace's Python outside the packages.

The packages lint themselves (each one's test_flake8_<package>.py and test_pep257_<package>.py);
this covers the integration tests under test/, bench/, scripts/ and the workspace root's
modules, with ament's configuration. The files lint_exclusions.PENDING names are left out.
"""

from ament_flake8.main import main_with_errors
from ament_pep257.main import main
from lint_exclusions import pending_files, WORKSPACE
import pytest

DIRECTORIES = ('test', 'bench', 'scripts')


def linted_paths():
    """Return the directories and root modules linted here, as absolute paths."""
    return ([str(WORKSPACE / directory) for directory in DIRECTORIES]
            + sorted(str(path) for path in WORKSPACE.glob('*.py')))


def excluded():
    """Return the PENDING files under the linted directories."""
    return [path for directory in DIRECTORIES for path in pending_files(WORKSPACE / directory)]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch, tmp_path):
    # ament_flake8 looks for AMENT_IGNORE markers under the cwd: not the workspace root, whose
    # build/ and install/ it would walk.
    monkeypatch.chdir(tmp_path)
    # One process: flake8's pool forks this process, whose threads (rclpy, BLAS) may hold
    # locks the children then wait on forever, or crash them.
    monkeypatch.setattr('multiprocessing.cpu_count', lambda: 1)
    rc, errors = main_with_errors(argv=linted_paths() + ['--exclude', *excluded()])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=linted_paths() + ['--exclude', *excluded()])
    assert rc == 0, 'Found code style errors / warnings'
