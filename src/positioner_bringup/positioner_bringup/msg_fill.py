"""Fill a ROS message (rclpy/rosidl instance) with random values, for round-trip tests.

Works by introspection (``get_fields_and_field_types``) and does not import rclpy.
"""

from __future__ import annotations

import random
import re
import string
from typing import Any

from positioner_bringup.errors import BringupError

_ARRAY = re.compile(r'^(?P<base>[\w/]+)\[(?P<size>\d*)\]$')
_BOUNDED = re.compile(r'^sequence<(?P<base>[\w/]+)(?:, ?\d+)?>$')

_INT_RANGES = {
    'int8': (-(2**7), 2**7 - 1),
    'uint8': (0, 2**8 - 1),
    'int16': (-(2**15), 2**15 - 1),
    'uint16': (0, 2**16 - 1),
    'int32': (-(2**31), 2**31 - 1),
    'uint32': (0, 2**32 - 1),
    'int64': (-(2**63), 2**63 - 1),
    'uint64': (0, 2**64 - 1),
}


def random_scalar(base: str, rng: random.Random) -> Any:
    """Random value of a primitive rosidl type name (e.g. 'double', 'uint8', 'string')."""
    if base in ('double', 'float64'):
        return rng.uniform(-1e3, 1e3)
    if base in ('float', 'float32'):
        return rng.randint(-999, 999) / 8  # exactly representable in float32
    if base in _INT_RANGES:
        lo, hi = _INT_RANGES[base]
        return rng.randint(lo, hi)
    if base in ('boolean', 'bool'):
        return rng.random() < 0.5
    if base in ('octet', 'byte'):
        return bytes([rng.randint(0, 255)])
    if base in ('char',):
        return rng.randint(0, 127)
    if base in ('string', 'wstring') or base.startswith('string<'):
        alphabet = string.ascii_letters + string.digits
        return ''.join(rng.choice(alphabet) for _ in range(rng.randint(1, 12)))
    raise BringupError(f'unsupported primitive type {base!r}')


def fill_random(msg: Any, rng: random.Random) -> Any:
    """Set every field of ``msg`` (recursively) to a random value; return ``msg``."""
    for name, type_name in msg.get_fields_and_field_types().items():
        current = getattr(msg, name)
        array = _ARRAY.match(type_name) or _BOUNDED.match(type_name)
        if array is not None:
            base = array.group('base')
            size_text = array.groupdict().get('size') or ''
            size = int(size_text) if size_text else rng.randint(0, 4)
            if '/' in base:
                element_type = type(current[0]) if len(current) else None
                if element_type is None:
                    continue
                setattr(msg, name, [fill_random(element_type(), rng) for _ in range(size)])
            else:
                setattr(msg, name, [random_scalar(base, rng) for _ in range(size)])
        elif '/' in type_name:
            fill_random(current, rng)
        else:
            setattr(msg, name, random_scalar(type_name, rng))
    return msg
