"""Gyro rates from ROS bags: ROS 1 ``.bag`` files and ROS 2 bags (a directory with
``metadata.yaml``, its storage SQLite 3 or MCAP), read with the ``rosbags`` package (no ROS needed).

Every ``sensor_msgs/msg/Imu`` topic gives three rate columns, ``TOPIC/angular_velocity.x``,
``.y`` and ``.z``, in rad/s (REP 103), timed by the messages' header stamps (the bag's receive
times where a header stamp is zero).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gyrocompass.core.errors import InputError

IMU_TYPES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")
AXES = ("x", "y", "z")


def is_rosbag(path: str) -> bool:
    """A ROS 1 bag file, a ROS 2 bag directory, or a file inside one."""
    p = Path(path)
    if p.suffix.lower() == ".bag" and p.is_file():
        return True
    if p.is_dir() and (p / "metadata.yaml").is_file():
        return True
    return p.suffix.lower() in (".mcap", ".db3") and (p.parent / "metadata.yaml").is_file()


def _bag_path(path: str) -> Path:
    p = Path(path)
    return p.parent if p.suffix.lower() in (".mcap", ".db3") else p


def _reader(path: str):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError(f"{path}: reading ROS bags needs the rosbags package: pip install 'gyrocompass[ros]'") from None

    return AnyReader([_bag_path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def rate_columns(path: str) -> list[str]:
    """The bag's rate columns: three per IMU topic."""
    try:
        with _reader(path) as reader:
            topics = sorted({c.topic for c in reader.connections if c.msgtype in IMU_TYPES})
    except InputError:
        raise
    except Exception as exc:  # rosbags raises its own error classes for every kind of damage
        raise InputError(f"{path}: not a readable ROS bag ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    return [f"{t}/angular_velocity.{a}" for t in topics for a in AXES]


def read_rates(path: str, column: str) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (integer ns) and rates (rad/s) of one column from :func:`rate_columns`."""
    topic, _, field = column.rpartition("/angular_velocity.")
    if not topic or field not in AXES:
        raise InputError(f"{path}: no column named {column!r}; columns: {', '.join(rate_columns(path))}")
    stamps, values = [], []
    try:
        with _reader(path) as reader:
            conns = [c for c in reader.connections if c.topic == topic and c.msgtype in IMU_TYPES]
            if not conns:
                raise InputError(f"{path}: no IMU topic {topic!r}; columns: {', '.join(rate_columns(path))}")
            for conn, bag_ns, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = msg.header.stamp
                ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
                stamps.append(ns if ns > 0 else int(bag_ns))
                values.append(float(getattr(msg.angular_velocity, field)))
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{path}: not a readable ROS bag ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if len(values) < 2:
        raise InputError(f"{path}: topic {topic!r} holds {len(values)} message(s); at least 4 are needed")
    return np.asarray(stamps, dtype=np.int64), np.asarray(values, dtype=np.float64)
