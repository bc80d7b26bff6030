"""Small helpers shared by the LeafSystems of this package."""

from __future__ import annotations

import dataclasses
import enum
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


def object_cache_producer(calc) -> ValueProducer:
    """A ValueProducer for a cache entry that holds an arbitrary Python object.

    ``calc(context, value)`` must call ``value.set_value(obj)``.
    """
    return ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=calc)


class RecordLayout:
    """A frozen dataclass stored as one discrete-state vector (Drake's named vectors).

    Every field of ``record_type`` is a scalar (float, int, bool or an ``IntEnum``: one
    entry) or a numpy array of the size ``sizes`` gives it. ``pack`` and ``unpack`` go
    through the dataclass' fields, so a field added to the record is stored, restored
    and covered by the one state group's cache ticket without being listed anywhere
    else. Arrays come back read-only: a record is a value.
    """

    def __init__(self, record_type: type, sizes: dict[str, int]):
        hints = typing.get_type_hints(record_type)
        self.record_type = record_type
        self._fields, offset = [], 0
        for field in dataclasses.fields(record_type):
            kind = hints[field.name]
            size = sizes.get(field.name, 1) if kind is np.ndarray else 1
            if kind is np.ndarray and field.name not in sizes:
                raise ValueError(f"the size of record field {field.name!r} is not given")
            self._fields.append((field.name, kind, slice(offset, offset + size)))
            offset += size
        self.size = offset

    def pack(self, record) -> np.ndarray:
        vector = np.empty(self.size)
        for name, kind, where in self._fields:
            value = getattr(record, name)
            vector[where] = value if kind is np.ndarray else float(value)
        return vector

    def unpack(self, vector: np.ndarray):
        values = {}
        for name, kind, where in self._fields:
            if kind is np.ndarray:
                array = np.array(vector[where], dtype=float)
                array.setflags(write=False)
                values[name] = array
            elif kind is bool:
                values[name] = bool(vector[where.start] > 0.5)
            elif kind is float:
                values[name] = float(vector[where.start])
            elif issubclass(kind, (int, enum.IntEnum)):
                values[name] = kind(int(vector[where.start]))
            else:
                raise TypeError(f"record field {name!r}: {kind} cannot be stored in a vector")
        return self.record_type(**values)

    def slice(self, name: str) -> slice:
        """Where field ``name`` lies in the vector."""
        for field, _, where in self._fields:
            if field == name:
                return where
        raise KeyError(name)
