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

"""Deterministic, non-default values for every field of a ROS 2 message type (introspection)."""

import importlib

SCALARS = {
    'boolean': lambda k: k % 2 == 0,
    'octet': lambda k: bytes([k % 256]),
    'char': lambda k: k % 128,
    'float': lambda k: k + 0.5,
    'double': lambda k: k * 1.25 + 0.125,
    'int8': lambda k: (k % 100) - 50,
    'uint8': lambda k: k % 200 + 1,
    'int16': lambda k: -k - 1,
    'uint16': lambda k: k + 7,
    'int32': lambda k: -1000 * k - 3,
    'uint32': lambda k: 1000 * k + 3,
    'int64': lambda k: -(2 ** 40) - k,
    'uint64': lambda k: 2 ** 40 + k,
    'string': lambda k: f'value-{k}',
}


def message_class(type_name):
    package, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def fill(message_type, seed=1):
    """Return an instance of ``message_type`` whose every field differs from its default."""
    message = message_type()
    fields = sorted(message_type.get_fields_and_field_types().items())
    for index, (field, kind) in enumerate(fields):
        key = seed * 31 + index
        # A bool has one value besides its default: a fixed pattern would leave half of them
        # at the default, where a field lost on the wire goes unnoticed.
        value = not getattr(message, field) if kind == 'boolean' else _value(kind, key)
        setattr(message, field, value)
    return message


def _value(kind, key):
    if kind.startswith('sequence<'):
        inner = kind[len('sequence<'):-1].split(',')[0]
        return [_value(inner, key + offset) for offset in range(2)]
    if kind.startswith('string<'):
        return SCALARS['string'](key)[:int(kind[7:-1])]
    if kind in SCALARS:
        return SCALARS[kind](key)
    if '[' in kind:  # fixed-size array
        inner, size = kind[:-1].split('[')
        return [_value(inner, key + offset) for offset in range(int(size))]
    return fill(message_class(kind), key)
