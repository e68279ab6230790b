"""The recorder's mcap writer writes, byte for byte, the bag rosbags' own Writer writes."""

import os
import random

import pytest
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer

from flexarm_control.evaluation.storage.mcap_writer import BagWriter
from flexarm_control.evaluation.typestore import flexarm_typestore

TYPES = ('sensor_msgs/msg/JointState', 'flexarm_msgs/msg/JointCommand',
         'std_msgs/msg/Float64MultiArray')


def _script(seed):
    """Return the writes of one bag: ``('write', topic, ns, data)`` or ``('close_chunk',)``."""
    rng = random.Random(seed)
    steps = []
    ns = 1_700_000_000_000_000_000
    for k in range(5000):
        ns += rng.choice((0, 1, 1_000_000, -3))  # equal, rising and out-of-order stamps
        size = rng.choice((0, 1, 7, 120, 301, 4096))
        data = bytes(rng.randrange(256) for _ in range(size))
        if k % 11 == 0:
            data = memoryview(data)  # raw subscriptions may hand either
        steps.append(('write', rng.randrange(len(TYPES)), ns, data))
        if rng.random() < 0.004:
            steps.append(('close_chunk',))
            if rng.random() < 0.3:
                steps.append(('close_chunk',))  # an empty chunk, as rosbags writes it
    # Large messages: rosbags' own 1 MiB limit closes chunks inside write().
    for k in range(40):
        steps.append(('write', k % 2, ns + k, bytes([k]) * 100_000))
    return steps


def _write(writer_class, folder, steps, compression):
    path = os.path.join(folder, 'bag')
    writer = writer_class(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    store = flexarm_typestore()
    connections = [writer.add_connection(f'/topic{i}', t, typestore=store)
                   for i, t in enumerate(TYPES)]
    for step in steps:
        if step[0] == 'write':
            _, index, ns, data = step
            writer.write(connections[index], ns, data)
        else:
            writer.storage.close_chunk()
    writer.close()
    return path


def _files(path):
    out = {}
    for name in sorted(os.listdir(path)):
        with open(os.path.join(path, name), 'rb') as f:
            out[name] = f.read()
    return out


@pytest.mark.parametrize('compression', [False, True], ids=['none', 'zstd'])
@pytest.mark.parametrize('seed', [1, 2])
def test_bag_is_the_bytes_rosbags_writes(tmp_path, seed, compression):
    steps = _script(seed)
    theirs = _files(_write(Writer, str(tmp_path / 'rosbags'), steps, compression))
    ours = _files(_write(BagWriter, str(tmp_path / 'ours'), steps, compression))
    assert sorted(ours) == ['bag.mcap', 'metadata.yaml']
    assert ours.keys() == theirs.keys()
    for name in ours:
        assert ours[name] == theirs[name], name  # mcap and metadata.yaml alike


def test_messages_read_back_in_order(tmp_path):
    steps = _script(3)
    path = _write(BagWriter, str(tmp_path), steps, False)
    written = [(f'/topic{s[1]}', s[2], bytes(s[3])) for s in steps if s[0] == 'write']
    with Reader(path) as reader:
        read = [(c.topic, ns, bytes(data)) for c, ns, data in reader.messages()]
    # rosbags reads in time order; equal stamps keep the order they were written in.
    assert sorted(read, key=lambda m: m[1]) == read
    assert sorted(read) == sorted(written)
    assert len(read) == len(written)
