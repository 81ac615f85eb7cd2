"""A frozen dataclass as one fixed-size binary record, its format derived from the fields.

The send process (:mod:`mavlink_bridge.offload`) receives each telemetry input (a
:class:`~mavlink_bridge.telemetry.TelemetryInput`, the firmware's
:class:`~fcu.telemetry.Snapshot` inside) through a pipe as such a record. Its
:mod:`struct` format is computed once, from the dataclass's type hints, so a field
added to the dataclass is in the record with no other edit. Field types and their
encoding:

================================= =============================================
field type                        encoded as
================================= =============================================
``float``                         ``d`` (float64: every value round-trips)
``bool``                          ``?``
``int``                           ``q`` (int64)
``tuple[float, ...]`` of n floats n × ``d``
an :class:`~enum.Enum`            its position among the members (``B``/``H``)
a dataclass                       its fields, flattened in place
================================= =============================================

Any other type is refused when the codec is built (:class:`TypeError`), not guessed
at; so is, when packed, a tuple of the wrong length (:class:`ValueError`) and an
``int`` or enum value the format cannot hold (:class:`struct.error`, :class:`KeyError`).

Speed: :meth:`DataclassStruct.pack` runs in the control loop's process, once per due
telemetry instant, so the codec writes its two functions out as Python source when it
is built (as :mod:`dataclasses` writes ``__init__``): packing is then one attribute
read per field and one ``struct.pack``, exactly the code one would write by hand, and
unpacking fills the instances' dictionaries without the frozen dataclass ``__init__``
(which sets each field through ``object.__setattr__``). :attr:`DataclassStruct.source`
shows the code.
"""

from __future__ import annotations

import dataclasses
import struct
import typing
from collections.abc import Callable
from enum import Enum
from itertools import groupby
from typing import Any, Generic, TypeVar

_T = TypeVar("_T")


@dataclasses.dataclass(frozen=True)
class _Leaf:
    """A field that is not a dataclass, and how it is encoded."""

    code: str  #: struct format of one value
    count: int = 1  #: values in the record (a tuple's length; 1 otherwise)
    members: tuple[Any, ...] = ()  #: an enum's members, in definition order


@dataclasses.dataclass(frozen=True)
class _Node:
    """A dataclass: its class and, per field in declaration order, a leaf or a nested node."""

    cls: type
    fields: tuple[tuple[str, _Leaf | _Node], ...]


def _node(cls: type) -> _Node:
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    return _Node(cls, tuple((name, _field(cls, name, hints[name])) for name in names))


def _field(cls: type, name: str, hint: Any) -> _Leaf | _Node:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is float:
        return _Leaf("d")
    if hint is bool:
        return _Leaf("?")
    if hint is int:
        return _Leaf("q")
    if origin is tuple and args and all(a is float for a in args):
        return _Leaf("d", len(args))
    if isinstance(hint, type) and issubclass(hint, Enum):
        members = tuple(hint)
        if len(members) > 0x10000:
            raise TypeError(f"{cls.__name__}.{name}: {hint.__name__} has too many members to encode")
        return _Leaf("B" if len(members) <= 0x100 else "H", 1, members)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _node(hint)
    raise TypeError(f"{cls.__name__}.{name}: cannot encode a field of type {hint!r}")


def _needs_init(cls: type) -> bool:
    """True if ``cls`` cannot be made by filling its instance dictionary."""
    return hasattr(cls, "__post_init__") or hasattr(cls, "__slots__")


class _Writer:
    """Writes the pack and unpack functions of one root dataclass (see :class:`DataclassStruct`)."""

    def __init__(self) -> None:
        self.codes: list[str] = []
        self.args: list[str] = []  #: pack's struct arguments, in record order
        self.pre: list[str] = []  #: pack's statements before the call
        self.values: list[str] = []  #: unpack's names of the record's values
        self.post: list[str] = []  #: unpack's statements after the call
        self.env: dict[str, Any] = {}  #: the functions' globals: classes, enum tables
        self._n = 0

    def name(self, prefix: str) -> str:
        self._n += 1
        return f"{prefix}{self._n}"

    def node(self, node: _Node, obj: str) -> str:
        """Emit ``node`` read from the expression ``obj``; return the unpack expression building it."""
        items = []
        for field, spec in node.fields:
            if isinstance(spec, _Node):
                inner = self.name("o")
                self.pre.append(f"{inner} = {obj}.{field}")
                items.append((field, self.node(spec, inner)))
            else:
                items.append((field, self.leaf(spec, f"{obj}.{field}")))
        cls = self.name("C")
        self.env[cls] = node.cls
        made = self.name("n")
        if _needs_init(node.cls):
            self.post.append(f"{made} = {cls}({', '.join(f'{k}={v}' for k, v in items)})")
        else:
            self.post.append(f"{made} = _new({cls})")
            self.post.append(f"{made}.__dict__.update({{{', '.join(f'{k!r}: {v}' for k, v in items)}}})")
        return made

    def leaf(self, leaf: _Leaf, read: str) -> str:
        self.codes.append(leaf.code * leaf.count)
        if leaf.members:
            index, members = self.name("I"), self.name("M")
            self.env[index] = {m: i for i, m in enumerate(leaf.members)}
            self.env[members] = leaf.members
            self.args.append(f"{index}[{read}]")
            value = self.name("v")
            self.values.append(value)
            return f"{members}[{value}]"
        if leaf.count == 1:
            value = self.name("v")
            self.args.append(read)
            self.values.append(value)
            return value
        parts = [self.name("v") for _ in range(leaf.count)]
        self.pre.append(f"{', '.join(parts)}, = {read}")  # a tuple of the wrong length raises here
        self.args.extend(parts)
        self.values.extend(parts)
        return f"({', '.join(parts)},)"


class DataclassStruct(Generic[_T]):
    """The binary record of a dataclass ``cls`` (see the module docstring for the encoding).

    Parameters
    ----------
    cls : type
        A dataclass whose fields (and nested dataclasses' fields) have the types the
        module docstring lists.

    Attributes
    ----------
    format : str
        The :mod:`struct` format (little-endian, no padding): the fields in declaration
        order, a nested dataclass's in its place.
    size : int
        Bytes per record.
    source : str
        The Python source of :meth:`pack` and :meth:`unpack_from`.

    Raises
    ------
    TypeError
        If a field has a type the record cannot hold.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Sample:
    ...     t_s: float
    ...     xyz_m: tuple[float, float, float]
    ...     valid: bool
    >>> codec = DataclassStruct(Sample)
    >>> codec.format, codec.size
    ('<4d?', 33)
    >>> codec.unpack_from(codec.pack(Sample(0.5, (1.0, 2.0, 3.0), True)))
    Sample(t_s=0.5, xyz_m=(1.0, 2.0, 3.0), valid=True)
    """

    def __init__(self, cls: type[_T]) -> None:
        w = _Writer()
        built = w.node(_node(cls), "obj")
        codes = "".join(w.codes)
        self.format = "<" + "".join(f"{len(run)}{c}" if len(run) > 1 else c
                                    for c, run in ((c, list(g)) for c, g in groupby(codes)))
        record = struct.Struct(self.format)
        self.size = record.size
        lines = ["def pack(obj):", *(f"    {s}" for s in w.pre), f"    return _pack({', '.join(w.args)})", "",
                 "def unpack_from(buf, offset=0):",
                 f"    {', '.join(w.values)}, = _unpack_from(buf, offset)",
                 *(f"    {s}" for s in w.post), f"    return {built}", ""]
        self.source = "\n".join(lines)
        env = {**w.env, "_pack": record.pack, "_unpack_from": record.unpack_from, "_new": object.__new__}
        exec(compile(self.source, f"<DataclassStruct {cls.__qualname__}>", "exec"), env)
        self.pack: Callable[[_T], bytes] = env["pack"]
        self._unpack_from: Callable[[bytes | bytearray | memoryview, int], _T] = env["unpack_from"]
        self.pack.__doc__ = f"The record of a {cls.__qualname__}: {self.size} bytes."

    def unpack_from(self, buf: bytes | bytearray | memoryview, offset: int = 0) -> _T:
        """The instance recorded at ``offset`` of ``buf`` (:attr:`size` bytes)."""
        return self._unpack_from(buf, offset)
