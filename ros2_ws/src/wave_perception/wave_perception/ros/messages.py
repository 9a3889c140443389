"""Message plumbing shared by nodes and tools: stamps as integer ns, message classes by type name."""

from __future__ import annotations

import importlib

from builtin_interfaces.msg import Time


def stamp_ns(stamp) -> int:
    """A builtin_interfaces/Time (e.g. ``header.stamp``) as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def time_from_ns(ns: int) -> Time:
    """A builtin_interfaces/Time of ``ns`` integer nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


class UnknownMessageType(ValueError):
    """A message type that is not importable in this ROS environment."""


def import_message_type(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Type`` (or ``pkg/Type``); UnknownMessageType if absent."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        pkg, name = parts[0], parts[2]
    elif len(parts) == 2:
        pkg, name = parts
    else:
        raise UnknownMessageType(f'malformed message type name {msgtype!r}')
    try:
        module = importlib.import_module(f'{pkg}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise UnknownMessageType(
            f'message type {msgtype} is not defined in this ROS environment (build or source the package {pkg})'
        ) from None
