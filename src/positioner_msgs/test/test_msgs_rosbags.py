"""Every positioner_msgs .msg/.srv parses with rosbags and round-trips against rclpy's CDR."""

from __future__ import annotations

import importlib
import json
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from positioner_bringup.msg_fill import fill_random

PKG_DIR = Path(__file__).resolve().parents[1]
MSG_FILES = sorted((PKG_DIR / 'msg').glob('*.msg'))
SRV_FILES = sorted((PKG_DIR / 'srv').glob('*.srv'))


def interface_texts() -> list[tuple[str, str]]:
    """(rosidl type name, msg text) of every message and service request/response."""
    items = [(f'positioner_msgs/msg/{p.stem}', p.read_text()) for p in MSG_FILES]
    for path in SRV_FILES:
        request, response = path.read_text().split('\n---\n')
        items.append((f'positioner_msgs/srv/{path.stem}_Request', request))
        items.append((f'positioner_msgs/srv/{path.stem}_Response', response))
    return items


INTERFACES = interface_texts()


def rosbags_name(type_name: str) -> str:
    """rosbags' name of a type: it files service parts as pkg/srv/msg/Name."""
    pkg, kind, name = type_name.split('/')
    return type_name if kind == 'msg' else f'{pkg}/{kind}/msg/{name}'


def rclpy_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


@pytest.fixture(scope='module')
def typestore() -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    for type_name, text in INTERFACES:
        store.register(get_types_from_msg(text, rosbags_name(type_name)))
    return store


def test_the_package_defines_the_six_messages_and_two_services() -> None:
    assert [p.stem for p in MSG_FILES] == sorted(
        [
            'SensorReadings',
            'PlatenState',
            'Setpoint',
            'CoilCurrents',
            'ControllerStatus',
            'DriverStatus',
        ]
    )
    assert [p.stem for p in SRV_FILES] == ['LoadAdaptation', 'SaveAdaptation']


@pytest.mark.parametrize(('type_name', 'text'), INTERFACES, ids=[t for t, _ in INTERFACES])
def test_rosbags_parses_the_definition_with_the_same_fields_as_rosidl(
    type_name: str, text: str, typestore: Typestore
) -> None:
    fields = [name for name, _ in typestore.get_msgdef(rosbags_name(type_name)).fields]
    assert fields == list(rclpy_class(type_name).get_fields_and_field_types())


@pytest.mark.parametrize('path', MSG_FILES, ids=[p.stem for p in MSG_FILES])
def test_rosbags_type_hash_equals_the_rosidl_hash(path: Path, typestore: Typestore) -> None:
    share = Path(get_package_share_directory('positioner_msgs'))
    description = json.loads((share / 'msg' / f'{path.stem}.json').read_text())
    type_name = f'positioner_msgs/msg/{path.stem}'
    expected = {h['type_name']: h['hash_string'] for h in description['type_hashes']}[type_name]
    assert typestore.hash_rihs01(type_name) == expected


def _assert_same(rosbags_obj: Any, rclpy_msg: Any) -> None:
    for name in rclpy_msg.get_fields_and_field_types():
        ours, theirs = getattr(rosbags_obj, name), getattr(rclpy_msg, name)
        if hasattr(theirs, 'get_fields_and_field_types'):
            _assert_same(ours, theirs)
        else:
            np.testing.assert_array_equal(np.asarray(ours), np.asarray(theirs), err_msg=name)


@pytest.mark.parametrize('seed', [0, 1, 2])
@pytest.mark.parametrize(('type_name', 'text'), INTERFACES, ids=[t for t, _ in INTERFACES])
def test_cdr_round_trips_between_rclpy_and_rosbags(
    type_name: str, text: str, seed: int, typestore: Typestore
) -> None:
    cls = rclpy_class(type_name)
    original = fill_random(cls(), random.Random(seed))
    assert original != cls()  # the filler really changed something
    raw = serialize_message(original)
    decoded = typestore.deserialize_cdr(raw, rosbags_name(type_name))
    _assert_same(decoded, original)
    again = bytes(typestore.serialize_cdr(decoded, rosbags_name(type_name)))
    # (not compared byte for byte: rclpy leaves CDR alignment padding uninitialised)
    assert deserialize_message(again, cls) == original
    assert len(again) == len(raw)


def test_status_and_state_constants_match_the_documented_codes() -> None:
    msg = rclpy_class('positioner_msgs/msg/SensorReadings')
    assert (
        msg.STATUS_OK,
        msg.STATUS_OUT_OF_RANGE,
        msg.STATUS_STALE,
        msg.STATUS_DROPOUT,
        msg.STATUS_FAULT,
    ) == (0, 1, 2, 3, 4)
    drv = rclpy_class('positioner_msgs/msg/DriverStatus')
    assert (drv.UNCONFIGURED, drv.DISARMED, drv.ARMED, drv.LANDING, drv.FAULT) == (0, 1, 2, 3, 4)
