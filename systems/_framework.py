"""Small helpers shared by the LeafSystems of this package."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import ValueProducer


def object_cache_producer(calc) -> ValueProducer:
    """A ValueProducer for a cache entry that holds an arbitrary Python object.

    ``calc(context, value)`` must call ``value.set_value(obj)``.
    """
    return ValueProducer(allocate=lambda: AbstractValue.Make(object()), calc=calc)
