"""Declared shapes of saved JSON, the check that names the field at fault, and their JSON Schema.

A shape says what a value must be: an object with its fields (:class:`Record`), a list
(:class:`ListOf`), a whole number or a finite number with bounds (:class:`Whole`,
:class:`Number`), a text with a pattern or a set of choices (:class:`Text`), true or false
(:class:`Flag`), one exact value (:class:`Exactly`), ``null`` or another shape (:class:`Maybe`),
an object of texts by name (:class:`Texts`), a pair ``[LOW, HIGH]`` of whole numbers
(:class:`Span`), one of several shapes (:class:`Either`).
The study's files (:mod:`.study_files`) and the session log's records (:mod:`.records`) are
declared with them; :func:`check` walks a parsed value along its shape and raises
:class:`ShapeError` for the first value that does not fit, naming it by its path
(``sessions[1].status``) and carrying it as :attr:`ShapeError.path` (``("sessions", 1, "status")``,
for a TOML file's line); :meth:`Shape.schema` is the shape as JSON Schema (draft 2020-12), and
:func:`filled` a checked value with the defaults its records declare.

Standard library only.
"""

from __future__ import annotations

import copy
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tui_irl.base.limits import MAX_SEED
from tui_irl.base.textsafe import shown

MAX_ITEMS = 100_000
"""The most items of a list whose shape names no other bound."""


class ShapeError(ValueError):
    """A value that does not fit its declared shape; the message names its field.

    ``path``: where the value at fault is, as the keys and indexes from the value checked
    (``("questions", 1, "scale")``); each object and list it is inside adds its part.
    """

    def __init__(self, message: str, path: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.path = path

    def inside(self, key: str | int) -> ShapeError:
        """The same error, its path now starting at ``key`` of the value around it."""
        self.path = (key, *self.path)
        return self


def show(value: object) -> str:
    """A value as a message shows it (JSON's words for what Python reads as nan and inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN" if math.isnan(value) else ("-" if value < 0 else "") + "Infinity"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        if len(value) <= 4 and not any(isinstance(v, (list, dict)) for v in value) and len(repr(value)) <= 40:
            return repr(value)
        return f"a list of {len(value):,} items"
    text = "null" if value is None else "true" if value is True else "false" if value is False else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def at(where: str, key: str | int) -> str:
    """The path of ``key`` inside the value at ``where``."""
    if isinstance(key, int):
        return f"{where}[{key}]"
    return f"{where}.{key}" if where else key


def wrong(where: str, want: str, value: object) -> ShapeError:
    """The error for ``value`` at ``where``, which must be ``want``."""
    return ShapeError(f"{where or 'the file'} must be {want}, not {show(value)}")


class Shape:
    """What a value must be: :meth:`check` raises :class:`ShapeError` if it is not."""

    @property
    def want(self) -> str:
        """What the value must be, as an error message says it."""
        return "a value"

    def check(self, value: object, where: str) -> None:
        raise NotImplementedError

    def schema(self) -> dict:
        """The shape as a JSON Schema."""
        raise NotImplementedError


@dataclass(frozen=True)
class Whole(Shape):
    """A whole number from ``low`` to ``high`` (not true or false, not 2.0)."""

    low: int
    high: int

    @property
    def want(self) -> str:
        high = "2**63-1" if self.high == MAX_SEED else f"{self.high:,}"
        return f"a whole number from {self.low} to {high}"

    def check(self, value: object, where: str) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or not self.low <= value <= self.high:
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        return {"type": "integer", "minimum": self.low, "maximum": self.high}


@dataclass(frozen=True)
class Number(Shape):
    """A finite number (a whole one too) in ``[low, high]``, ``(low, high]`` with ``low_open``."""

    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False

    @property
    def want(self) -> str:
        if self.low == -math.inf and self.high == math.inf:
            return "a finite number"
        return f"a number in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"

    def check(self, value: object, where: str) -> None:
        if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
                or not (self.low < value if self.low_open else self.low <= value) or not value <= self.high):
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        out: dict = {"type": "number"}
        if self.low != -math.inf:
            out["exclusiveMinimum" if self.low_open else "minimum"] = self.low
        if self.high != math.inf:
            out["maximum"] = self.high
        return out


@dataclass(frozen=True)
class Text(Shape):
    """A text: any (not empty), one of ``choices``, or one that matches ``pattern`` (told as ``meaning``).

    ``most``: its longest length in characters (0: no bound); ``printable``: no control or
    format characters.
    """

    choices: tuple[str, ...] = ()
    pattern: re.Pattern | None = None
    meaning: str = "a text"
    most: int = 0
    printable: bool = False

    @property
    def want(self) -> str:
        return "one of " + ", ".join(self.choices) if self.choices else self.meaning

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, str) or not value:
            raise wrong(where, self.want, value)
        if self.most and len(value) > self.most:
            raise ShapeError(f"{where} is {len(value):,} characters long; at most {self.most:,}")
        if self.printable and not value.isprintable():
            raise ShapeError(f"{where} must not hold control characters: '{shown(value)[:60]}'")
        if (self.choices and value not in self.choices) or (self.pattern is not None
                                                             and not self.pattern.fullmatch(value)):
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        if self.choices:
            return {"enum": list(self.choices)}
        out: dict = {"type": "string", "minLength": 1}
        if self.most:
            out["maxLength"] = self.most
        if self.pattern is not None:
            out["pattern"] = f"^(?:{self.pattern.pattern})$"
        return out


@dataclass(frozen=True)
class Flag(Shape):
    """true or false."""

    want = "true or false"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, bool):
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        return {"type": "boolean"}


@dataclass(frozen=True)
class Exactly(Shape):
    """One value and no other (a format's name, its version)."""

    value: object

    @property
    def want(self) -> str:
        return show(self.value)

    def check(self, value: object, where: str) -> None:
        if value != self.value or type(value) is not type(self.value):
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        return {"const": self.value}


@dataclass(frozen=True)
class Maybe(Shape):
    """``null`` or the ``inner`` shape."""

    inner: Shape

    @property
    def want(self) -> str:
        return f"null or {self.inner.want}"

    def check(self, value: object, where: str) -> None:
        if value is None:
            return
        container = {ListOf: list, Record: dict}.get(type(self.inner))
        if container is not None and isinstance(value, container):
            self.inner.check(value, where)  # the right kind: the message names the item inside that is wrong
            return
        try:
            self.inner.check(value, where)
        except ShapeError:
            raise wrong(where, self.want, value) from None

    def schema(self) -> dict:
        return {"anyOf": [{"type": "null"}, self.inner.schema()]}


@dataclass(frozen=True)
class ListOf(Shape):
    """A list of ``least`` to ``most`` items of the ``item`` shape."""

    item: Shape
    most: int = MAX_ITEMS
    least: int = 0
    meaning: str = ""
    """What an error says the list must be, if not ``a list of at most … items``."""

    @property
    def want(self) -> str:
        if self.meaning:
            return self.meaning
        if self.least == self.most:
            return f"a list of {self.most:,} items"
        return f"a list of at most {self.most:,} items"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, list) or not self.least <= len(value) <= self.most:
            raise wrong(where, self.want, value)
        for i, item in enumerate(value):
            try:
                self.item.check(item, at(where, i))
            except ShapeError as exc:
                raise exc.inside(i) from None

    def schema(self) -> dict:
        out = {"type": "array", "items": self.item.schema(), "maxItems": self.most}
        if self.least:
            out["minItems"] = self.least
        return out


@dataclass(frozen=True)
class Texts(Shape):
    """An object of texts by name: at most ``most``, names of 1 to ``name_most`` characters each.

    Each value is a text of at most ``value_most`` characters.
    """

    most: int
    name_most: int
    value_most: int

    @property
    def want(self) -> str:
        return f"an object of at most {self.most} texts"

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, dict) or len(value) > self.most:
            raise wrong(where, self.want, value)
        for name, text in value.items():
            if not 1 <= len(name) <= self.name_most:
                raise ShapeError(f"{where} must have names of 1 to {self.name_most} characters, not {show(name)}")
            if not isinstance(text, str) or len(text) > self.value_most:
                raise wrong(at(where, name), f"a text of at most {self.value_most:,} characters", text).inside(name)

    def schema(self) -> dict:
        return {"type": "object", "maxProperties": self.most,
                "propertyNames": {"minLength": 1, "maxLength": self.name_most},
                "additionalProperties": {"type": "string", "maxLength": self.value_most}}


@dataclass(frozen=True)
class Record(Shape):
    """An object with ``fields`` (all present unless ``optional``); ``rule`` checks them together.

    ``closed``: no other field may appear (else fields a later version may add are let through);
    an unknown one is named with the fields allowed. ``docs``: what each field means, for the
    schema and for the error of a field that is missing. ``defaults``: the value of a field left
    out (such a field is optional; :func:`filled` puts it in).
    """

    fields: dict[str, Shape]
    optional: tuple[str, ...] = ()
    rule: Callable[[dict, str], None] | None = field(default=None, compare=False)
    closed: bool = False
    docs: dict[str, str] = field(default_factory=dict, compare=False)
    defaults: dict[str, object] = field(default_factory=dict, compare=False)
    want: str = field(default="an object", compare=False)

    def check(self, value: object, where: str) -> None:
        if not isinstance(value, dict):
            raise wrong(where, self.want, value)
        if self.closed:
            for key in value:
                if key not in self.fields:
                    raise ShapeError(f"{where or 'the file'} has an unknown key {show(key)} "
                                     f"(allowed: {', '.join(self.fields)})", (key,))
        for key, shape in self.fields.items():
            if key not in value:
                if key in self.optional or key in self.defaults:
                    continue
                raise ShapeError(f"{at(where, key)} is missing" + (f" ({self.docs[key]})" if key in self.docs else ""))
            try:
                shape.check(value[key], at(where, key))
            except ShapeError as exc:
                raise exc.inside(key) from None
        if self.rule is not None:
            self.rule(value, where)

    def schema(self) -> dict:
        properties = {}
        for key, shape in self.fields.items():
            properties[key] = shape.schema()
            if key in self.defaults:
                properties[key] = {**properties[key], "default": self.defaults[key]}
            if key in self.docs:
                properties[key] = {"description": self.docs[key], **properties[key]}
        return {"type": "object", "properties": properties,
                "required": [k for k in self.fields if k not in self.optional and k not in self.defaults],
                "additionalProperties": not self.closed}


@dataclass(frozen=True)
class Span(Shape):
    """A pair ``[LOW, HIGH]`` of whole numbers with ``low <= LOW < HIGH <= high`` (a scale's ends)."""

    low: int
    high: int

    @property
    def want(self) -> str:
        return f"[LOW, HIGH], whole numbers with {self.low} <= LOW < HIGH <= {self.high}"

    def check(self, value: object, where: str) -> None:
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, int) for v in value)
                or not self.low <= value[0] < value[1] <= self.high):
            raise wrong(where, self.want, value)

    def schema(self) -> dict:
        end = {"type": "integer", "minimum": self.low, "maximum": self.high}
        return {"type": "array", "prefixItems": [end, end], "items": False, "minItems": 2,
                "description": "LOW < HIGH"}


@dataclass(frozen=True)
class Either(Shape):
    """A value of one of the ``options`` shapes."""

    options: tuple[Shape, ...]

    @property
    def want(self) -> str:
        return " or ".join(o.want for o in self.options)

    def check(self, value: object, where: str) -> None:
        for option in self.options:
            try:
                option.check(value, where)
                return
            except ShapeError:
                continue
        raise wrong(where, self.want, value)

    def schema(self) -> dict:
        return {"anyOf": [o.schema() for o in self.options]}


def check(data: object, shape: Shape) -> None:
    """Check a parsed file against its shape.

    Raises:
        ShapeError: naming the first field that does not fit and what it must be.
    """
    shape.check(data, "")


def filled(data: object, shape: Shape) -> object:
    """A copy of ``data`` (checked against ``shape``) with every default its records declare put in."""
    if isinstance(shape, Maybe) and data is not None:
        return filled(data, shape.inner)
    if isinstance(shape, ListOf) and isinstance(data, list):
        return [filled(item, shape.item) for item in data]
    if isinstance(shape, Record) and isinstance(data, dict):
        out = {key: filled(value, shape.fields[key]) if key in shape.fields else value
               for key, value in data.items()}
        for key, default in shape.defaults.items():
            out.setdefault(key, copy.deepcopy(default))
        return out
    return data


def write_schema(argv: list[str], module: str, what: str, text: Callable[[], str]) -> int:
    """``python -m MODULE FILE``: write ``text()`` (a JSON Schema) to FILE; the exit status.

    No FILE: a usage line saying ``what`` is written; a FILE that cannot be written: one line
    naming it, status 2.
    """
    if len(argv) != 1 or not argv[0].strip():
        print(f"usage: python -m {module} FILE  ({what})", file=sys.stderr)
        return 2
    try:
        Path(argv[0]).write_text(text(), encoding="utf-8")
    except OSError as exc:
        print(f"tui-irl: error: cannot write {shown(argv[0])}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    return 0
