"""Settings that describe themselves: each field of a settings dataclass says, once, its
type, default, limits, unit and help, and every face is built from that.

A field made with :func:`setting` carries a :class:`Setting` in its metadata. From it:
- :func:`check` validates an instance (the dataclass calls it in ``__post_init__``) and
  raises :class:`SettingError`, which names the field;
- :func:`relief.cli.options.setting_options` makes the CLI's click options and maps a
  field to its flag in error messages;
- :func:`parse` turns a web form's or a JSON body's values into an instance, with the
  same checks;
- :func:`describe` lists them for ``/api/defaults``, from which the web page builds its
  form.

Adding a setting is adding one field (see docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

KINDS = ("float", "int", "choice", "flag", "formats", "ids", "path")


@dataclass(frozen=True)
class Setting:
    """What one settings field is.

    Attributes:
        kind: ``float``, ``int``, ``choice``, ``flag`` (bool), ``formats`` (a set of
            names from ``choices``, comma-separated in text), ``ids`` (positive whole
            numbers, ``1,3`` in text) or ``path`` (a file or folder name).
        help: one sentence for a user.
        label: the name a page shows (default: from the field's name).
        flag: the CLI flag (default: ``--`` and the field's name with dashes).
        unit: the unit of the value (``mm``, ``degrees``, ``px``), shown with the help.
        low / high: the limits of a number; ``low_open`` / ``high_open`` exclude them.
        choices: the allowed values of a ``choice`` or ``formats``.
        optional: None is allowed (a default decided elsewhere, said in ``default_text``).
        zero_is_none: a 0 given by a user means None (``--max-triangles 0``).
        instead_of: the field this one replaces when given (``width_mm`` for ``long_side_mm``).
        folder: a ``path`` names a folder (else a file); both must exist.
        default_text: the default in words, where the field's default is None.
        web: shown in the web app's form.
        name, default: filled in from the dataclass field by :func:`settings`.
    """

    kind: str
    help: str
    label: str = ""
    flag: str = ""
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    optional: bool = False
    zero_is_none: bool = False
    instead_of: str = ""
    folder: bool = False
    default_text: str = ""
    web: bool = True
    name: str = ""
    default: Any = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"setting kind must be one of {', '.join(KINDS)}, got {self.kind!r}")

    @property
    def title(self) -> str:
        return self.label or self.name.replace("_", " ").capitalize()

    def limits_text(self) -> str:
        """The range in words, e.g. ``above 0 and at most 10000 mm``."""
        parts = []
        if self.low is not None:
            parts.append(f"{'above' if self.low_open else 'at least'} {_number(self.low)}")
        if self.high is not None:
            parts.append(f"{'below' if self.high_open else 'at most'} {_number(self.high)}")
        text = " and ".join(parts)
        return f"{text} {self.unit}".strip() if text else ""

    def as_dict(self) -> dict:
        """JSON-ready description (``/api/defaults``)."""
        described = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        described.update(title=self.title, choices=list(self.choices), limits=self.limits_text(),
                         default=list(self.default) if isinstance(self.default, tuple) else self.default)
        return described


def _number(value: float) -> str:
    return f"{int(value):d}" if float(value).is_integer() else f"{value:g}"


class SettingError(ValueError):
    """A setting's value is refused; ``setting`` says which (its name, flag and label)."""

    def __init__(self, setting: Setting, problem: str, value: Any = dataclasses.MISSING):
        self.setting, self.problem, self.value = setting, problem, value
        super().__init__(self.worded(setting.name))

    def worded(self, name: str) -> str:
        """The message with the setting called ``name`` (a flag, a page's label)."""
        got = "" if self.value is dataclasses.MISSING else f", got {self.value!r}"
        return f"{name} {self.problem}{got}"


def setting(default: Any = None, **description) -> Any:
    """A dataclass field with its :class:`Setting` (keyword arguments) in the metadata."""
    return field(default=default, metadata={"setting": Setting(**description)})


def settings(cls_or_instance) -> list[Setting]:
    """The described fields of a settings dataclass, in order, with name, flag and default."""
    found = []
    for f in dataclasses.fields(cls_or_instance):
        described = f.metadata.get("setting")
        if described is not None:
            found.append(dataclasses.replace(described, name=f.name, default=f.default,
                                             flag=described.flag or "--" + f.name.replace("_", "-")))
    return found


def check(instance) -> None:
    """Validate every described field of ``instance``; :class:`SettingError` for the first bad one."""
    for described in settings(instance):
        check_value(described, getattr(instance, described.name))


def check_value(described: Setting, value: Any) -> None:
    """Validate one value against its setting."""
    if value is None:
        if not described.optional:
            raise SettingError(described, "must be given", value)
        return
    kind = described.kind
    if kind in ("float", "int"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SettingError(described, "must be a number", value)
        if kind == "int" and not float(value).is_integer():
            raise SettingError(described, "must be a whole number", value)
        if not math.isfinite(value) or not _within(described, value):
            raise SettingError(described, f"must be {described.limits_text() or 'a finite number'}", value)
    elif kind == "choice" and value not in described.choices:
        raise SettingError(described, f"must be one of {', '.join(map(str, described.choices))}", value)
    elif kind == "formats":
        unknown = sorted(set(value) - set(described.choices))
        if unknown:
            raise SettingError(described, f"names unknown output format(s) {', '.join(unknown)}; choose from "
                               f"{', '.join(described.choices)}")
        if not value:
            raise SettingError(described, f"names nothing; choose from {', '.join(described.choices)}")
    elif kind == "ids":
        if not value or any(isinstance(v, bool) or not isinstance(v, int) for v in value) or \
                min(value) < (described.low or 1) or max(value) > (described.high or math.inf):
            raise SettingError(described, f"must be ids {described.limits_text()}", value)
    elif kind == "flag" and not isinstance(value, bool):
        raise SettingError(described, "must be true or false", value)


def _within(described: Setting, value: float) -> bool:
    low, high = described.low, described.high
    if low is not None and (value <= low if described.low_open else value < low):
        return False
    return not (high is not None and (value >= high if described.high_open else value > high))


def from_text(described: Setting, text: Any) -> Any:
    """A value given as text (a form field, a CLI option, JSON) -> the setting's type.

    Empty text is None for optional settings; :class:`SettingError` for text of the wrong type.

    >>> from_text(Setting("ids", "persons"), "3, 1,3")
    (1, 3)
    """
    if text is None or (isinstance(text, str) and not text.strip()):
        return None
    kind = described.kind
    try:
        if kind == "float":
            value = float(text)
        elif kind == "int":
            value = float(text) if isinstance(text, str) else text
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError
        elif kind == "flag":
            value = text if isinstance(text, bool) else str(text).strip().lower() in ("1", "true", "yes", "on")
        elif kind == "formats":
            value = tuple(sorted({item.strip().lower() for item in str(text).split(",") if item.strip()}))
        elif kind == "ids":
            items = text if isinstance(text, (list, tuple)) else str(text).split(",")
            value = tuple(sorted({int(str(item).strip()) for item in items if str(item).strip()}))
        else:
            value = str(text)
    except (TypeError, ValueError):
        wanted = {"float": "a number", "int": "a whole number", "ids": "ids such as 1,3"}.get(kind, "text")
        raise SettingError(described, f"must be {wanted}", text) from None
    if described.zero_is_none and value == 0:
        return None
    return value


def parse(cls, values: dict, base=None, *, names: tuple[str, ...] | None = None):
    """An instance of ``cls`` from text values (a form, a JSON body), over ``base``.

    Only the settings in ``names`` (default: those shown on the web) are read; others in
    ``values`` are ignored. A setting with ``instead_of`` given replaces that one.
    Raises :class:`SettingError` (or ValueError from the dataclass's own cross-checks).
    """
    base = base if base is not None else cls()
    changes = {}
    for described in settings(cls):
        if described.name not in values or not (described.name in names if names is not None else described.web):
            continue
        value = from_text(described, values[described.name])
        if value is None and not described.optional:
            continue  # an empty field keeps the base's value
        changes[described.name] = value
    for described in settings(cls):
        if described.instead_of and changes.get(described.name) is not None:
            changes[described.instead_of] = None
        elif described.instead_of and changes.get(described.instead_of) is not None:
            changes[described.name] = None
    return dataclasses.replace(base, **changes)


def describe(cls, *, web_only: bool = True) -> list[dict]:
    """The settings of ``cls`` as JSON-ready dicts (for the web page's form)."""
    return [s.as_dict() for s in settings(cls) if s.web or not web_only]
