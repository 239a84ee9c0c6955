"""Hostile data files: a message says what a file is not, never what it contains (issue 15)."""

import os

import pytest

from descswarm_geo.errors import MapError
from descswarm_geo.formats import read_geojson, read_movingai, read_ros_map
from descswarm_geo.formats._common import kind

SECRET = "DESCSWARM_SECRET_TOKEN_4711"


@pytest.fixture
def secret_file(tmp_path):
    p = tmp_path / "passwd"
    p.write_text(f"root:x:0:0:{SECRET}:/root:/bin/bash\nuser:{SECRET}\n")
    return p


@pytest.mark.parametrize("reader", [read_movingai, read_ros_map, read_geojson])
def test_content_of_a_non_map_file_is_not_echoed(reader, secret_file):
    with pytest.raises(MapError) as err:
        reader(secret_file)
    msg = str(err.value)
    assert str(secret_file) in msg
    assert SECRET not in msg and "root:x" not in msg


@pytest.mark.parametrize("reader", [read_movingai, read_ros_map, read_geojson])
def test_proc_and_devices_are_refused_as_not_regular(reader, tmp_path):
    os.environ[SECRET] = SECRET
    for path in ("/proc/self/environ", "/dev/null", "/dev/zero"):
        if not os.path.exists(path):
            continue
        with pytest.raises(MapError, match="not a regular file") as err:
            reader(path)
        assert SECRET not in str(err.value)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(MapError, match="not a regular file"):
        reader(fifo)  # refused before it is opened (an open would block)


def test_kind_describes_without_contents():
    assert kind("hunter2 password") == "a string of 16 characters"
    assert kind([1, "x"]) == "a list of 2 items"
    assert kind({"a": "secret"}) == "a mapping of 1 keys"
    assert kind(3.5) == "float 3.5" and kind(None) == "NoneType None"
