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
The byte form of the planner's results, for the result store (ROS-free).

A result (stable poses, a Gauss map, a transition matrix, the capturing grasps, ...) is a tree
of the core's frozen dataclasses, tuples, dicts, numbers and numpy arrays. It is written as a
JSON tree with the arrays' raw bytes after it, zlib-compressed; nothing is pickled. Reading it
back constructs only dataclasses defined in the pivot_planner package and numeric arrays, so a
store file from elsewhere can at worst give a wrong number, never run code.

Objects the result shares with the loaded part (its PartModel, its stable poses) are written
as references and resolved to the part's own objects on reading: a matrix read from the store
is ``matrix.part is part.model``, as a computed one is.
"""

import dataclasses
import json
import math
import struct
import sys
import zlib
from typing import Dict, List, Mapping

import numpy as np

__all__ = ['encode', 'decode', 'jsonable', 'ResultFormatError', 'FORMAT']

FORMAT = 1                                # the byte layout below; bump when it changes
_MAGIC = b'PVRS'
_PACKAGE = 'pivot_planner.'               # dataclasses read back come from this package only
_NUMERIC_KINDS = 'biufc'                  # array dtypes read back: no objects, no strings


class ResultFormatError(ValueError):
    """Bytes that are not a result this module wrote (corrupt, or another format)."""


def encode(value, refs: Mapping[str, object] = None) -> bytes:
    """
    Return the bytes of ``value``; an object that ``is`` one of ``refs`` is written as its name.

    Raises TypeError naming a value of a type it cannot write.
    """
    by_id = {id(target): name for name, target in (refs or {}).items()}
    arrays: List[np.ndarray] = []
    tree = _encode(value, by_id, arrays)
    header, chunks, offset = [], [], 0
    for array in arrays:
        data = np.ascontiguousarray(array).tobytes()
        header.append([array.dtype.str, list(array.shape), offset, len(data),
                       bool(array.flags.writeable)])
        chunks.append(data)
        offset += len(data)
    text = json.dumps({'tree': tree, 'arrays': header}, separators=(',', ':'),
                      allow_nan=False).encode('utf-8')
    body = struct.pack('<Q', len(text)) + text + b''.join(chunks)
    return _MAGIC + struct.pack('<H', FORMAT) + zlib.compress(body, 6)


def decode(data: bytes, refs: Mapping[str, object] = None):
    """Return the value ``encode`` wrote; raises ResultFormatError for anything else."""
    if not isinstance(data, (bytes, bytearray, memoryview)) or len(data) < 6 or \
            bytes(data[:4]) != _MAGIC:
        raise ResultFormatError('not a pivot_planner result')
    (version,) = struct.unpack('<H', bytes(data[4:6]))
    if version != FORMAT:
        raise ResultFormatError(f'result format {version}, this planner reads {FORMAT}')
    try:
        body = zlib.decompress(bytes(data[6:]))
        (length,) = struct.unpack('<Q', body[:8])
        document = json.loads(body[8:8 + length].decode('utf-8'))
        blob = memoryview(body)[8 + length:]
        arrays = [_array(blob, *entry) for entry in document['arrays']]
        return _decode(document['tree'], dict(refs or {}), arrays)
    except ResultFormatError:
        raise
    except (zlib.error, struct.error, ValueError, KeyError, TypeError, IndexError,
            AttributeError) as error:
        raise ResultFormatError(f'corrupt result: {type(error).__name__}: {error}') from None


def jsonable(value):
    """
    Return a JSON-able plain form of a parameter value: what the store's keys are made of.

    Dataclasses as field dicts, arrays as lists, floats exact.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {'$class': type(value).__name__,
                **{f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()]
    if isinstance(value, (np.generic,)):
        return jsonable(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (set, frozenset)):
        return sorted(jsonable(v) for v in value)
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if value is None or isinstance(value, (bool, int, str)):
        return value
    raise TypeError(f'a store key cannot hold a {type(value).__name__}')


# -- the tree ---------------------------------------------------------------------------------
def _encode(value, refs: Dict[int, str], arrays: list):
    name = refs.get(id(value))
    if name is not None:
        return {'$r': name}
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.generic):
        if value.dtype.kind not in _NUMERIC_KINDS + '?':
            raise TypeError(f'cannot store a numpy {value.dtype} scalar')
        return {'$s': value.dtype.str, 'v': _encode(value.item(), refs, arrays)}
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else {'$f': repr(value)}
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in _NUMERIC_KINDS + '?':
            raise TypeError(f'cannot store a numpy array of {value.dtype}')
        arrays.append(value)
        return {'$a': len(arrays) - 1}
    if isinstance(value, tuple):
        return {'$t': [_encode(v, refs, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, refs, arrays) for v in value]
    if isinstance(value, frozenset):
        return {'$fs': [_encode(v, refs, arrays) for v in value]}
    if isinstance(value, dict):
        return {'$d': [[_encode(k, refs, arrays), _encode(v, refs, arrays)]
                       for k, v in value.items()]}
    cls = type(value)
    if dataclasses.is_dataclass(value) and cls.__module__.startswith(_PACKAGE):
        return {'$c': f'{cls.__module__}:{cls.__qualname__}',
                'f': {f.name: _encode(getattr(value, f.name), refs, arrays)
                      for f in dataclasses.fields(value)}}
    raise TypeError(f'cannot store a {cls.__module__}.{cls.__qualname__}')


def _decode(node, refs, arrays):
    if node is None or isinstance(node, (bool, int, float, str)):
        return node
    if isinstance(node, list):
        return [_decode(v, refs, arrays) for v in node]
    if not isinstance(node, dict) or len(node) not in (1, 2):
        raise ResultFormatError(f'unexpected node {str(node)[:60]!r}')
    if '$r' in node:
        if node['$r'] not in refs:
            raise ResultFormatError(f'reference to {node["$r"]!r}, which the part has not')
        return refs[node['$r']]
    if '$a' in node:
        return arrays[node['$a']]
    if '$f' in node:
        if node['$f'] not in ('nan', 'inf', '-inf'):
            raise ResultFormatError(f'not a float: {node["$f"]!r}')
        return float(node['$f'])
    if '$s' in node:
        dtype = _numeric_dtype(node['$s'])
        return dtype.type(_decode(node['v'], refs, arrays))
    if '$t' in node:
        return tuple(_decode(v, refs, arrays) for v in node['$t'])
    if '$fs' in node:
        return frozenset(_decode(v, refs, arrays) for v in node['$fs'])
    if '$d' in node:
        return {_decode(k, refs, arrays): _decode(v, refs, arrays) for k, v in node['$d']}
    if '$c' in node:
        cls = _dataclass(node['$c'])
        names = {f.name for f in dataclasses.fields(cls)}
        given = node['f']
        if set(given) != names:
            raise ResultFormatError(f'{cls.__qualname__}: fields {sorted(given)}, the code has '
                                    f'{sorted(names)}')
        # Frozen dataclasses, built as they were (no __init__ / __post_init__ checks rerun).
        instance = object.__new__(cls)
        for key, value in given.items():
            object.__setattr__(instance, key, _decode(value, refs, arrays))
        return instance
    raise ResultFormatError(f'unexpected node {str(node)[:60]!r}')


def _dataclass(path: str):
    module_name, _, qualname = path.partition(':')
    if not module_name.startswith(_PACKAGE) or not qualname or '.' in qualname:
        raise ResultFormatError(f'class {path!r} is not one of the planner\'s')
    # Only modules the planner has imported: a stored name never makes it import anything.
    cls = getattr(sys.modules.get(module_name), qualname, None)
    if not isinstance(cls, type) or not dataclasses.is_dataclass(cls):
        raise ResultFormatError(f'{path!r} is not a dataclass of the planner')
    return cls


def _numeric_dtype(text):
    dtype = np.dtype(text)
    if dtype.kind not in _NUMERIC_KINDS + '?':
        raise ResultFormatError(f'array dtype {text!r} is not numeric')
    return dtype


def _array(blob, dtype, shape, offset, length, writeable):
    dtype = _numeric_dtype(dtype)
    if offset < 0 or length < 0 or offset + length > len(blob) or \
            int(np.prod(shape, dtype=np.int64)) * dtype.itemsize != length:
        raise ResultFormatError('array bytes out of range')
    array = np.frombuffer(blob[offset:offset + length], dtype=dtype).reshape(shape).copy()
    array.flags.writeable = bool(writeable)
    return array
