"""High-level controllers behind one interface, registered by name and imported lazily.

Each registry entry names the controller class and the config dataclass beside it (``PIConfig``
in ``pi.py``); the ``controllers:`` section of the offboard config holds one mapping per name,
validated against that class. A controller without a config class (the learned policies) takes
the whole config tree: it checks its embedded metadata against it. Add a controller with
:func:`register_controller`; its class takes ``(cfg, limits)``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from offboard.controllers.base import ControlInput, Controller
from typedconfig import ConfigError, load_section
from typedconfig.registry import Entry, Registry
from wire.command import CommandLimits

__all__ = [
    "CONTROLLERS",
    "ControlInput",
    "Controller",
    "ControllerConfigs",
    "UnknownControllerError",
    "controller_class",
    "controller_config_class",
    "controller_from_config",
    "controller_names",
    "make_controller",
    "register_controller",
]


class UnknownControllerError(KeyError):
    """A controller name that is not registered; the message lists the registered names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


CONTROLLERS: Registry[Callable[..., Controller]] = Registry(
    "controller",
    {
        "pi": Entry("offboard.controllers.pi:PIController", "offboard.controllers.pi:PIConfig"),
        "pure-pursuit": Entry(
            "offboard.controllers.pure_pursuit:PurePursuitController",
            "offboard.controllers.pure_pursuit:PurePursuitConfig",
        ),
        "pure-pursuit-integral": Entry(
            "offboard.controllers.pursuit_integral:PursuitIntegralController",
            "offboard.controllers.pursuit_integral:PursuitIntegralConfig",
        ),
        "sac": Entry("offboard.controllers.onnx_policy:SacPolicy", extra="offboard"),
        "sac-ic": Entry("offboard.controllers.onnx_policy:SacIcPolicy", extra="offboard"),
        "sac-ic-paper": Entry(
            "offboard.controllers.onnx_policy:SacIcPaperPolicy", extra="offboard"
        ),
    },
    error=UnknownControllerError,
)


def register_controller(
    name: str,
    target: str | Callable[..., Controller],
    config: str | type | None = None,
    extra: str | None = None,
) -> None:
    """Register ``target`` ("module:Class" or a class/factory taking (cfg, limits)) as ``name``.

    ``config``: its config dataclass ("module:Class" or the class; default: the class's
    ``config_class``); ``extra``: the extra that installs its libraries.
    """
    CONTROLLERS.register(name, target, config, extra)


def controller_names() -> tuple[str, ...]:
    """The registered controller names, sorted."""
    return CONTROLLERS.names()


def controller_class(name: str) -> Any:
    """The class (or factory) registered as ``name``, imported on first use."""
    return CONTROLLERS.get(name)


def controller_config_class(
    name: str, error: Callable[[str], Exception] | None = None
) -> type | None:
    """The config dataclass of controller ``name`` (None: it takes the whole config tree)."""
    declared = CONTROLLERS.config_class(name, error)
    if declared is not None:
        return declared
    return getattr(CONTROLLERS.get(name, error), "config_class", None)


def make_controller(name: str, cfg: Any = None, limits: CommandLimits | None = None) -> Controller:
    """A new controller ``name`` with its own config ``cfg`` (None: its defaults) and limits."""
    return controller_class(name)(cfg, limits if limits is not None else CommandLimits())


def controller_from_config(name: str, cfg: Any, limits: CommandLimits) -> Controller:
    """Controller ``name`` (a registered name or a path to an exported .onnx policy) built from
    the offboard config tree ``cfg``: its section of ``cfg.controllers``, or the whole tree."""
    if name.endswith(".onnx"):
        from offboard.controllers.onnx_policy import OnnxPolicy

        return OnnxPolicy(cfg, limits, path=name)
    if controller_config_class(name) is None:
        return make_controller(name, cfg, limits)
    return make_controller(name, cfg.controllers.section(name), limits)


@dataclass(frozen=True)
class ControllerConfigs:
    """The ``controllers:`` section: per controller name, its config (the class its entry declares).

    A controller the file does not name runs with its config class's defaults.
    """

    sections: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_config(cls, data: Any, source: str, key: str = "controllers") -> ControllerConfigs:
        """Validate ``{name: {...keys...}}`` (the typedconfig hook of this section)."""
        if not isinstance(data, Mapping):
            raise ConfigError(source, key, f"must be a mapping, got {type(data).__name__}")
        sections: dict[str, Any] = {}
        for name, value in data.items():
            dotted = f"{key}.{name}"

            def error(message: str, dotted: str = dotted) -> ConfigError:
                return ConfigError(source, dotted, message)

            config_cls = controller_config_class(str(name), error)
            if config_cls is None:
                raise ConfigError(
                    source,
                    dotted,
                    "this controller has no settings of its own (a learned policy follows the "
                    "highlevel and loop sections it was trained with)",
                )
            sections[str(name)] = load_section(value or {}, config_cls, source, dotted)
        return cls(sections)

    def section(self, name: str) -> Any:
        """The config of controller ``name`` (its class's defaults when the file gives none)."""
        if name in self.sections:
            return self.sections[name]
        config_cls = controller_config_class(name)
        return None if config_cls is None else config_cls()
