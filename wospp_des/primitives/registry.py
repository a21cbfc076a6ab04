"""The name registry of the primitive catalogue: the one place names are resolved.

:data:`REGISTRY` maps config names to :class:`Primitive` subclasses; the catalogue
(:mod:`wospp_des.primitives`) fills it when imported, users add theirs with
:func:`register`. Compositions look their phases up here too, so this module imports
no primitive.
"""

from __future__ import annotations

from typing import Any

from wospp_des.engine.primitive import Primitive, did_you_mean
from wospp_des.errors import ConfigError

__all__ = ["REGISTRY", "get", "primitive_class", "register"]

#: Primitive classes by config name.
REGISTRY: dict[str, type[Primitive]] = {}


def register(cls: type[Primitive]) -> type[Primitive]:
    """Make a :class:`Primitive` subclass available by its ``name`` (usable as decorator)."""
    if not cls.name:
        raise ConfigError(f"{cls.__name__} needs a non-empty class attribute 'name'")
    REGISTRY[cls.name] = cls
    return cls


def primitive_class(name: object) -> type[Primitive]:
    """The registered :class:`Primitive` subclass called ``name`` in configs.

    Raises
    ------
    ConfigError
        Unknown name (with a "did you mean" hint and the known names).
    """
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ConfigError(
            f"primitive.name: unknown primitive {name!r}"
            + (did_you_mean(name, tuple(REGISTRY)) if isinstance(name, str) else "")
            + f"; known: {', '.join(sorted(REGISTRY))}",
            key="primitive.name",
        )
    return cls


def get(name: str | Primitive | type[Primitive], **options: Any) -> Primitive:
    """A primitive instance from a registered name, a class, or an instance."""
    if isinstance(name, Primitive):
        if options:
            raise ConfigError("options cannot be given with a primitive instance")
        return name
    if isinstance(name, type) and issubclass(name, Primitive):
        return name(**options)
    return primitive_class(name)(**options)
