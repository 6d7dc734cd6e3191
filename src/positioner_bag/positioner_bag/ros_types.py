"""Resolve ROS message classes and QoS text by name (rclpy-free, imports generated modules)."""

from __future__ import annotations

import importlib
from typing import Any

import yaml


def message_class(msgtype: str) -> Any:
    """Return the generated Python class of ``pkg/msg/Name``.

    Raises
    ------
    ImportError
        The package's Python message module is not importable (not built or not sourced).
    """
    pkg, kind, name = msgtype.split('/')
    module = importlib.import_module(f'{pkg}.{kind}')
    return getattr(module, name)


def qos_yaml(profiles: list[dict[str, Any]]) -> str:
    """Render QoS profiles (rosbag2 v8 integer form) as the YAML text rosbag2 stores."""
    return yaml.safe_dump(profiles, sort_keys=False).strip() if profiles else ''
