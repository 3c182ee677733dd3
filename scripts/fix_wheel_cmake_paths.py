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
Rewrite the build-machine paths that the ROS 2 Jazzy wheels hard-code in CMake files.

The wheels' exported CMake targets name /opt/python/cp311-cp311/... as include directories;
CMake refuses a target whose include directory does not exist, so interface packages fail
to build until those strings point into this venv. Only files inside the venv are changed.
"""
import pathlib
import sys
import sysconfig

BUILD_MACHINE_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BUILD_MACHINE_SITE = '/opt/python/cp311-cp311/lib/python3.11/site-packages'


def main(venv: str) -> int:
    paths = sysconfig.get_paths()
    replacements = {BUILD_MACHINE_INCLUDE: paths['include'], BUILD_MACHINE_SITE: paths['purelib']}
    changed = 0
    for cmake_file in pathlib.Path(venv, 'share').rglob('*.cmake'):
        text = cmake_file.read_text(errors='surrogateescape')
        if '/opt/python/cp311' not in text:
            continue
        for old, new in replacements.items():
            text = text.replace(old, new)
        cmake_file.write_text(text, errors='surrogateescape')
        changed += 1
    print(f'[setup] rewrote build-machine paths in {changed} CMake files')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
