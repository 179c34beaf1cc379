"""ROS 1 bags and ROS 2 bags (SQLite 3 and MCAP storage) written by the rosbags package, read by allan."""

import json

import numpy as np
import pytest

from gyrocompass.cli.main import main
from gyrocompass.io.recordings import open_recording


def _write_bag(path, storage, n=3000, rate_hz=100.0, sd=(0.001, 0.002, 0.004)):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    if storage == "ros1":
        from rosbags.rosbag1 import Writer as Writer1

        ts = get_typestore(Stores.ROS1_NOETIC)
    else:
        ts = get_typestore(Stores.ROS2_HUMBLE)
    Imu, Header, Time = ts.types["sensor_msgs/msg/Imu"], ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    Quat, Vec3 = ts.types["geometry_msgs/msg/Quaternion"], ts.types["geometry_msgs/msg/Vector3"]
    rng = np.random.default_rng(4)
    rates = np.column_stack([s * rng.normal(size=n) for s in sd])
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    t0 = 1_765_000_000 * 10**9
    writer = Writer1(path) if storage == "ros1" else Writer(path, version=8, storage_plugin=plugin)
    with writer as w:
        conn = w.add_connection("/imu/data", Imu.__msgtype__, typestore=ts)
        cov = np.zeros(9)
        for i in range(n):
            ns = t0 + int(round(i * 1e9 / rate_hz))
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            header = Header(seq=i, stamp=stamp, frame_id="imu") if storage == "ros1" else Header(stamp=stamp, frame_id="imu")
            msg = Imu(header=header,
                      orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=cov,
                      angular_velocity=Vec3(x=rates[i, 0], y=rates[i, 1], z=rates[i, 2]),
                      angular_velocity_covariance=cov, linear_acceleration=Vec3(x=0.0, y=0.0, z=9.81),
                      linear_acceleration_covariance=cov)
            raw = ts.serialize_ros1(msg, Imu.__msgtype__) if storage == "ros1" else ts.serialize_cdr(msg, Imu.__msgtype__)
            w.write(conn, ns + 5_000_000, raw)
    return rates


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "ros1"])
def test_a_ros_bag_is_read_axis_by_axis(tmp_path, storage, capsys):
    bag = tmp_path / ("bag.bag" if storage == "ros1" else "bag")
    rates = _write_bag(bag, storage)
    rec = open_recording(bag, column="/imu/data/angular_velocity.y")
    assert rec.units == "rad/s" and rec.rate_hz == pytest.approx(100.0, rel=1e-9) and rec.time.uniform
    np.testing.assert_array_equal(rec.source.read(0, rec.n_samples), rates[:, 1])
    # allan takes the three axes in one call
    assert main(["allan", str(bag), "--json"]) == 0
    docs = json.loads(capsys.readouterr().out)
    assert [d["column"] for d in docs] == [f"/imu/data/angular_velocity.{a}" for a in "xyz"]
    for d, sd in zip(docs, (0.001, 0.002, 0.004)):
        # white noise of sd per sample at 100 Hz: ARW = sd / sqrt(100) rad/sqrt(s), in deg/sqrt(h)
        assert d["noise"]["arw_deg_rth"] == pytest.approx(np.degrees(sd / 10) * 60, rel=0.1)
    if storage == "mcap":
        (mcap,) = bag.glob("*.mcap")
        assert main(["allan", str(mcap), "--column", "/imu/data/angular_velocity.z", "--json"]) == 0
        assert json.loads(capsys.readouterr().out)[0]["n_samples"] == 3000


def test_a_damaged_bag_is_one_line(tmp_path, capsys):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 99}\n")
    assert main(["allan", str(bag)]) == 2
    err = capsys.readouterr().err.strip()
    assert "not a readable ROS bag" in err and len(err.splitlines()) == 1


def test_a_bag_without_the_rosbags_package_is_one_line(tmp_path, monkeypatch, capsys):
    """rosbags is an extra now ([ros]): a plain install meets a bag with a line that says so."""
    import builtins

    from gyrocompass.cli.main import main

    bag = tmp_path / "imu.bag"
    bag.write_bytes(b"#ROSBAG V2.0\n")
    real_import = builtins.__import__

    def no_rosbags(name, *a, **kw):
        if name.startswith("rosbags"):
            raise ImportError(name)
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    assert main(["allan", str(bag)]) == 2
    err = capsys.readouterr().err.strip()
    assert "pip install 'gyrocompass[ros]'" in err and len(err.splitlines()) == 1, err
