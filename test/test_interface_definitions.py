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
Test the generated pivot_msgs Python types against their interface files.

Against their .msg/.srv/.action files parsed here, independently of rosidl: the same fields
in the same order with the same types, the same constants; every file is built (CMakeLists
lists it); and the round trip's filled values set every field away from its default, so that
a field lost on the wire would be noticed.
"""

import pathlib
import re

import pytest

import pivot_msgs.action
import pivot_msgs.msg
import pivot_msgs.srv
from interface_fill import fill

SOURCE = pathlib.Path(__file__).resolve().parents[1] / 'src' / 'pivot_msgs'
FILES = sorted(p.relative_to(SOURCE).as_posix() for kind in ('msg', 'srv', 'action')
               for p in (SOURCE / kind).glob(f'*.{kind}'))
# rosidl's names for the IDL primitive types of the .msg grammar
PRIMITIVES = {'bool': 'boolean', 'byte': 'octet', 'char': 'uint8', 'float32': 'float',
              'float64': 'double', 'int8': 'int8', 'uint8': 'uint8', 'int16': 'int16',
              'uint16': 'uint16', 'int32': 'int32', 'uint32': 'uint32', 'int64': 'int64',
              'uint64': 'uint64', 'string': 'string'}


def _idl_type(text):
    """Return the get_fields_and_field_types() spelling of a .msg field type."""
    array = re.fullmatch(r'(.+)\[(<=)?(\d*)\]', text)
    if array:
        inner, bounded, size = array.groups()
        inner = _idl_type(inner)
        if not size:
            return f'sequence<{inner}>'
        return f'sequence<{inner}, {size}>' if bounded else f'{inner}[{size}]'
    bounded = re.fullmatch(r'string<=(\d+)', text)
    if bounded:
        return f'string<{bounded.group(1)}>'
    if text in PRIMITIVES:
        return PRIMITIVES[text]
    return text if '/' in text else f'pivot_msgs/{text}'


def _parse(lines):
    """(fields [(name, type)], constants {name: text value}) of one section."""
    fields, constants = [], {}
    for line in lines:
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        kind, rest = line.split(None, 1)
        if '=' in rest:
            name, value = (s.strip() for s in rest.split('=', 1))
            constants[name] = (kind, value)
        else:
            fields.append((rest.split()[0], _idl_type(kind)))
    return fields, constants


def _sections(relative):
    """Return {generated class: section text lines} for one interface file."""
    path = SOURCE / relative
    kind, name = path.suffix[1:], path.stem
    parts, current = [[]], None
    for line in path.read_text().splitlines():
        if line.strip() == '---':
            parts.append([])
        else:
            parts[-1].append(line)
    if kind == 'msg':
        assert len(parts) == 1, relative
        return {getattr(pivot_msgs.msg, name): parts[0]}
    if kind == 'srv':
        assert len(parts) == 2, relative
        current = getattr(pivot_msgs.srv, name)
        return {current.Request: parts[0], current.Response: parts[1]}
    assert len(parts) == 3, relative
    current = getattr(pivot_msgs.action, name)
    return {current.Goal: parts[0], current.Result: parts[1], current.Feedback: parts[2]}


def _constant(kind, text):
    if kind == 'bool':
        return text.lower() == 'true'
    if kind.startswith('float'):
        return float(text)
    if kind == 'string':
        return text.strip('"\'')
    return int(text, 0)


def test_every_interface_file_is_built():
    cmake = (SOURCE / 'CMakeLists.txt').read_text()
    listed = sorted(re.findall(r'"((?:msg|srv|action)/\w+\.(?:msg|srv|action))"', cmake))
    assert listed == FILES


@pytest.mark.parametrize('relative', FILES)
def test_generated_types_match_the_definition_file(relative):
    for generated, lines in _sections(relative).items():
        fields, constants = _parse(lines)
        assert list(generated.get_fields_and_field_types().items()) == fields, generated
        for name, (kind, value) in constants.items():
            assert getattr(generated, name) == _constant(kind, value), (generated, name)


@pytest.mark.parametrize('relative', FILES)
def test_the_round_trip_values_differ_from_the_default_in_every_field(relative):
    for generated in _sections(relative):
        filled, default = fill(generated), generated()
        for name in generated.get_fields_and_field_types():
            assert getattr(filled, name) != getattr(default, name), (generated, name)
