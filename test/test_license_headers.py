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
Every Python file of the workspace opens with the Apache-2.0 license header.

The check ament_copyright makes in a generated ament_python package (its wheel does not exist),
once for the whole workspace: the packages' code and tests under src/, the integration tests
under test/, bench/, scripts/ and the workspace root's own modules. A shebang line may come
first. The files lint_exclusions.PENDING names are left out until their branches are merged.
"""

from lint_exclusions import is_pending, WORKSPACE
import pytest

# The packages' license (package.xml, setup.py), as ros2/examples states it.
HEADER = '''\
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
'''
CHECKED_DIRECTORIES = ('src', 'test', 'bench', 'scripts')


def header_problem(text):
    """
    Return what is wrong with the opening of a Python file's ``text``, or None.

    The header must be the first thing in the file, after an optional shebang line and blank
    lines, and followed by a blank line or the end of the file.
    """
    body = text.split('\n', 1)[1] if text.startswith('#!') else text
    body = body.lstrip('\n')
    if not body.startswith(HEADER):
        first = body.split('\n', 1)[0]
        return f'does not open with the license header (first line: {first!r})'
    if body[len(HEADER):].strip() and not body[len(HEADER):].startswith('\n'):
        return 'has no blank line after the license header'
    return None


def python_files():
    """Return the workspace's .py files the check covers, relative to the workspace root."""
    files = [path for path in WORKSPACE.glob('*.py')]
    for directory in CHECKED_DIRECTORIES:
        files.extend(path for path in (WORKSPACE / directory).rglob('*.py')
                     if not any(part.startswith(('.', '_')) and part != '__init__.py'
                                for part in path.relative_to(WORKSPACE).parts))
    return sorted(path.relative_to(WORKSPACE) for path in files if not is_pending(path))


@pytest.mark.parametrize('text, problem', [
    (HEADER + '\n"""Docstring."""\n', None),
    ('#!/usr/bin/env python3\n\n' + HEADER + '\nimport os\n', None),
    (HEADER, None),
    ('"""Docstring first."""\n\n' + HEADER, 'does not open with the license header'),
    (HEADER.replace('2026', '2025'), 'does not open with the license header'),
    (HEADER.replace('Apache License, Version 2.0', 'MIT License'),
     'does not open with the license header'),
    (HEADER + 'import os\n', 'has no blank line after the license header'),
    ('', 'does not open with the license header'),
])
def test_header_check_tells_good_from_bad(text, problem):
    found = header_problem(text)
    assert (found is None) if problem is None else (found or '').startswith(problem), found


@pytest.mark.copyright
@pytest.mark.linter
def test_every_python_file_has_the_license_header():
    files = python_files()
    assert len(files) > 100, f'found only {len(files)} Python files under {WORKSPACE}'
    problems = [f'{path}: {problem}' for path in files
                if (problem := header_problem((WORKSPACE / path).read_text('utf-8')))]
    assert not problems, (f'{len(problems)} of {len(files)} files lack the license header '
                          f'(copy it from {files[0]}):\n' + '\n'.join(problems))
