"""Parameter records of the model's components, as numba takes them.

Each component's constants are a ``NamedTuple`` (typed, named, built from the
:class:`~sb3_mun.config.MUNConfig`); :func:`pack` turns one into a one-element numpy
structured array with the same field names, which a compiled kernel reads as
``p = record[0]; p.coverage_radius_m``. numba types a structured array from its dtype at
every call in about 0.2 microseconds, a tuple field by field in several: on the env's hot
path that is the difference.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

_TYPES = {"float": np.float64, "int": np.int64, "bool": np.bool_}
_DTYPES: Dict[type, np.dtype] = {}


def record_dtype(cls: type) -> np.dtype:
    """The structured dtype of a ``NamedTuple`` class whose fields are ``float``, ``int`` or
    ``bool``.

    :param cls: the record class
    """
    if cls not in _DTYPES:
        fields = []
        for name in cls._fields:
            kind = cls.__annotations__[name]
            # a string, a ForwardRef (postponed annotations) or the type itself
            kind = kind if isinstance(kind, str) else getattr(kind, "__forward_arg__", None) or kind.__name__
            if kind not in _TYPES:
                raise ValueError(f"{cls.__name__}.{name}: a record field must be float, int or bool, not {kind}")
            fields.append((name, _TYPES[kind]))
        _DTYPES[cls] = np.dtype(fields)
    return _DTYPES[cls]


def merge(*packed: np.ndarray) -> np.ndarray:
    """One packed record with the fields of several (a field in two must hold one value).

    The kernels read their fields by name, so a merged record stands for each of its parts:
    the fused step passes one argument instead of three (one typing at dispatch, not three).

    :param packed: packed records (:func:`pack`)
    :raises ValueError: a field with two values
    """
    fields: Dict[str, Any] = {}
    types: Dict[str, Any] = {}
    for rec in packed:
        for name in rec.dtype.names:
            value = rec[0][name]
            if name in fields and fields[name] != value:
                raise ValueError(f"records disagree on {name}: {fields[name]!r} and {value!r}")
            fields[name], types[name] = value, rec.dtype[name]
    return np.array([tuple(fields.values())], dtype=np.dtype(list(types.items())))


def pack(record: Tuple[Any, ...]) -> np.ndarray:
    """A ``NamedTuple`` record as the one-element structured array kernels take.

    :param record: an instance of a record class (fields ``float``, ``int`` or ``bool``)
    """
    return np.array([tuple(record)], dtype=record_dtype(type(record)))
