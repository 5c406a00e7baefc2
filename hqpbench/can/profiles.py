"""CAN profiles by name: hqpbench's own, then those plugins add (entry-point group
``hqpbench.can_profiles``; the entry point's name is the profile's name).

Read once, when first asked. Listing the names imports nothing (python-can, cantools and
canopen load when a profile is used); a plugin whose import fails or whose class is no
``CanProfile`` of a known protocol version is left out with one line naming it.
"""

from __future__ import annotations

import importlib
from importlib import metadata

from ..entry_points import load_group
from ..exceptions import CanConfigError
from .profile import PROTOCOLS, CanProfile

GROUP = "hqpbench.can_profiles"

#: name -> "module:Class" in this package
BUILTIN = {"dbc": "dbc_profile:DbcProfile", "fd": "dbc_profile:FdProfile", "cia402": "cia402_profile:Cia402Profile"}

_plugins: dict | None = None
_problems: list[str] = []


def _check(cls, name: str) -> str | None:
    if not (isinstance(cls, type) and issubclass(cls, CanProfile)):
        return f"is {cls!r}, not a subclass of hqpbench.can.profile.CanProfile"
    if cls.name != name:
        return f"declares name {cls.name!r}, but its entry point is named {name!r}"
    if cls.PROTOCOL not in PROTOCOLS:
        return f"speaks profile protocol {cls.PROTOCOL!r}; this hqpbench speaks {', '.join(map(str, PROTOCOLS))}"
    return None


def _plugin_profiles() -> dict:
    global _plugins
    if _plugins is None:
        _plugins, problems = load_group(GROUP, "CAN profile", BUILTIN, _check)
        _problems.extend(problems)
    return _plugins


def profile_names() -> list[str]:
    """Every profile's name, without importing any: hqpbench's own first, then the plugins'
    (a broken plugin's name too: choosing it gives its one-line problem)."""
    names = list(BUILTIN)
    names += sorted({ep.name for ep in metadata.entry_points(group=GROUP)} - set(BUILTIN))
    return names


def problems() -> list[str]:
    """One line per profile plugin left out."""
    _plugin_profiles()
    return list(_problems)


def profile_source(name: str) -> tuple[str, str | None]:
    found = _plugin_profiles().get(name)
    return ("hqpbench", None) if found is None else (found[1], found[2])


def get_profile(name: str) -> type[CanProfile]:
    """The profile class named ``name``, or one CanConfigError listing the valid names."""
    if name in BUILTIN:
        module, attr = BUILTIN[name].split(":")
        return getattr(importlib.import_module(f"{__package__}.{module}"), attr)
    found = _plugin_profiles().get(name)
    if found is not None:
        return found[0]
    left_out = [line for line in problems() if f"plugin {name!r}" in line]
    if left_out:
        raise CanConfigError(left_out[0])
    raise CanConfigError(f"unknown CAN profile {name!r}; valid profiles: {', '.join(profile_names())}")


def readers_of(setting: str) -> list[str]:
    """The profiles (hqpbench's own) that read a setting, for the refusal's advice."""
    return [name for name in BUILTIN if setting in get_profile(name).reads]


def describe_profiles() -> tuple[list[dict], list[str]]:
    """(one row per profile: name, origin, summary, settings read, emulator options; the
    plugins left out), for ``hqpbench profiles``."""
    rows = []
    for name in profile_names():
        try:
            cls = get_profile(name)
        except CanConfigError:
            continue  # a left-out plugin: said in the second list
        source, version = profile_source(name)
        rows.append({"profile": name, "from": source if version is None else f"{source} {version}",
                     "protocol": cls.PROTOCOL, "summary": cls.summary, "reads": list(cls.reads),
                     "emulator_options": list(cls.emulator_options)})
    return rows, problems()
