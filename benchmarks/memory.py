"""Rough memory held by a map: numpy buffers plus Python object sizes, each object counted once."""

from __future__ import annotations

import sys

import numpy as np


def deep_sizeof(*objs) -> int:
    """Bytes reachable from `objs`: `sys.getsizeof` of every distinct object (a numpy array
    reports its own buffer; a view adds its base once), recursing through containers,
    instance dicts and slots. Classes, modules and functions are not followed. Shared
    objects (one `inf` in a million-slot list) count once; allocator overhead is ignored.
    """
    seen: set[int] = set()
    stack = list(objs)
    total = 0
    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, type | type(sys) | type(deep_sizeof)):
            continue
        seen.add(id(obj))
        total += sys.getsizeof(obj)
        if isinstance(obj, np.ndarray):
            if obj.base is not None:
                stack.append(obj.base)
        elif isinstance(obj, dict):
            stack.extend(obj.keys())
            stack.extend(obj.values())
        elif isinstance(obj, list | tuple | set | frozenset):
            stack.extend(obj)
        else:
            if hasattr(obj, "__dict__"):
                stack.append(vars(obj))
            for name in getattr(type(obj), "__slots__", ()):
                if hasattr(obj, name):
                    stack.append(getattr(obj, name))
    return total
