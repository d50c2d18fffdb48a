"""Hydra configs composed from the project's ``conf/`` folder into typed dataclasses.

Commands take Hydra overrides (``scene=house_2 path.max_frames=50``); the composed config is merged into
the command's dataclass schema, so a wrong type or an unknown key fails before any work starts. Override
mistakes (an unknown option of a group, an unknown key) become an ``InputError`` naming the override and,
for an unknown option, the options there are.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from pathlib import Path
from typing import Any, TypeVar

from hydra import compose, initialize_config_dir
from hydra.errors import HydraException, MissingConfigException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from semmap.errors import InputError

T = TypeVar("T")


def config_dir() -> Path:
    """The project's ``conf/`` folder (beside the package in a source checkout or editable install)."""
    path = Path(__file__).resolve().parents[1] / "conf"
    if not path.is_dir():
        raise InputError("semmap's conf/ folder was not found beside the package; install semmap from a source "
                         "checkout (pip install -e .)", path=path)
    return path


def group_options(group: str) -> list[str]:
    """The options of a config group (the yaml files in ``conf/<group>/``)."""
    return sorted(p.stem for p in (config_dir() / group).glob("*.yaml"))


def compose_config(config_name: str, overrides: list[str], schema: type[T]) -> T:
    """Compose ``conf/<config_name>.yaml`` with ``overrides`` and return it as an instance of ``schema``."""
    moved = moved_overrides(overrides, schema)
    if moved:
        key, new = moved[0]
        raise InputError(f"Could not override '{key}': the key has moved; it is {new} now", field="overrides")
    try:
        with initialize_config_dir(str(config_dir()), version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=list(overrides))
    except MissingConfigException as err:
        raise _unknown_option(overrides, err) from None
    except HydraException as err:
        raise InputError(_composition_error(err), field="overrides") from None
    return to_schema(cfg, schema, what=config_name)


def to_schema(cfg: Any, schema: type[T], what: str = "config") -> T:
    """Merge a composed config into ``schema`` (checking keys and types) and build the dataclass."""
    try:
        base = OmegaConf.structured(schema)
        _writable(base)  # frozen dataclasses give read-only nodes; to_object makes them frozen again
        merged = OmegaConf.merge(base, cfg)
        return OmegaConf.to_object(merged)
    except OmegaConfBaseException as err:
        key = getattr(err, "full_key", None) or ""
        raise InputError(str(err).splitlines()[0], field=key or what) from None
    except InputError:
        raise   # it names its own field
    except ValueError as err:
        raise InputError(str(err), field=what) from None


def register_schema(name: str, schema: type) -> None:
    """Store ``schema`` (a dataclass) in Hydra's ConfigStore as ``name``, writable, for a root config's defaults.

    A root config that lists it first is typed from the start: every field of every stage exists, so a user
    can override any of them (``detector.min_points=50``) and a wrong type fails at composition.
    """
    from hydra.core.config_store import ConfigStore

    node = OmegaConf.structured(schema)
    _writable(node)
    ConfigStore.instance().store(name=name, node=node)


def _writable(node: Any) -> None:
    OmegaConf.set_readonly(node, False)
    for key in (range(len(node)) if OmegaConf.is_list(node) else list(node.keys())):
        child = node._get_node(key)
        if OmegaConf.is_config(child):
            _writable(child)


def moved_key(key: str, schema: type) -> str | None:
    """Where a dotted ``key`` of ``schema`` is now if a dataclass on its way lists it in its ``MOVED_KEYS`` (old
    key -> new, relative to that dataclass), else None: ``registration.voxel_size`` of ``PipelineConfig`` is
    ``registration.clouds.voxel_size``."""
    node: Any = schema
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not dataclasses.is_dataclass(node):
            return None
        moved = getattr(node, "MOVED_KEYS", {})
        fields = {f.name for f in dataclasses.fields(node)}
        if part in moved and (part not in fields or i == len(parts) - 1):   # ``prior`` was a key, is a part now
            return ".".join([*parts[:i], moved[part], *parts[i + 1:]])
        if part not in fields:
            return None
        node = typing.get_type_hints(node).get(part)
    return None


def moved_overrides(overrides: list[str], schema: type) -> list[tuple[str, str]]:
    """Each override (``key=value``, ``+key=value``, sweeps alike) of a key that has moved: the key and where it
    is now."""
    found = []
    for override in overrides:
        key = override.lstrip("+~").partition("=")[0]
        new = moved_key(key, schema) if "=" in override else None
        if new is not None:
            found.append((key, new))
    return found


def _composition_error(err: HydraException) -> str:
    """What went wrong composing: Hydra's first line and the reason (an unknown key, a wrong type)."""
    message = str(err).splitlines()[0]
    cause = err.__cause__
    if not isinstance(cause, OmegaConfBaseException):
        return message
    return f"{message.rstrip('.')}: {str(cause).splitlines()[0]}"


def _unknown_option(overrides: list[str], err: Exception) -> InputError:
    for override in overrides:
        group, _, option = override.lstrip("+~").partition("=")
        if "." not in group and (config_dir() / group).is_dir() and option not in group_options(group):
            return InputError(f"unknown option {option!r}; options: {', '.join(group_options(group))}",
                              field=f"override {override}")
    return InputError(str(err).splitlines()[0], field="overrides")


@dataclasses.dataclass(frozen=True)
class FieldDoc:
    """One leaf field of a config schema: its dotted key, declared type, value and ``#:`` comment."""

    key: str
    type: str
    value: Any
    doc: str


def documented_fields(config: Any, prefix: str = "") -> list[FieldDoc]:
    """Every leaf field of the config dataclass ``config`` (nested dataclasses walked), in declaration order.

    Each field's text is its ``#:`` comment in the class body (the convention Sphinx's autodoc reads), so the
    configuration reference is generated from the schema the commands validate against and cannot drift from it.
    """
    docs = field_comments(type(config))
    out = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value):
            out += documented_fields(value, f"{prefix}{f.name}.")
        else:
            out.append(FieldDoc(prefix + f.name, str(f.type), value, docs.get(f.name, "")))
    return out


def field_comments(cls: type) -> dict[str, str]:
    """Field name -> the ``#:`` comment above it in ``cls``'s body or its dataclass bases'.

    A comment covers the run of fields right below it (``#: Image size, pixels.`` above ``width`` and
    ``height``), up to a blank line or the next comment.
    """
    comments: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        collecting: list[str] = []
        current = ""
        for line in inspect.getsource(klass).splitlines()[1:]:
            text = line.strip()
            if text.startswith("#:"):
                collecting.append(text[2:].strip())
                continue
            name, colon, _ = text.partition(":")
            if colon and name.isidentifier() and not text.startswith(("def ", "class ", "@", "return ")):
                if collecting:
                    current, collecting = " ".join(collecting), []
                if current:
                    comments[name] = current
                continue
            current, collecting = "", []
    return comments
