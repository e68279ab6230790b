"""
Bags a crash leaves behind: mcap files cut anywhere, sqlite3 without metadata or mid-write.

The mcap files are written by the ``mcap`` library (small chunks) and cut at byte offsets
around every chunk boundary and at random; which messages a reader can have is worked out
here from the intact file's own chunk index (the mcap library's reader) or, for an
unchunked file, from its record framing. Every message of a complete chunk (every complete
record) must come back, nothing else, with a one-line notice; no cut may raise anything but
a one-line BagError. The sqlite3 databases are left by a writer process that exits without
closing them.
"""

import os
import pickle
import shutil
import struct
import subprocess
import sys
import textwrap

import bag_fixtures as bf
import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from flexarm_control.cli import main
from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.pipeline import evaluate_bag

REFERENCE = '/position_setpoints'
MEASURED = '/joint_states'


@pytest.fixture(scope='module')
def scenario():
    return bf.setpoint_scenario(samples=4000)


def full_messages(path):
    """(topic, log time, payload) of every message, read by the mcap library."""
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        return [(channel.topic, message.log_time, bytes(message.data)) for _, channel, message
                in make_reader(stream).iter_messages(log_time_order=False)]


def chunk_spans(path):
    """(start offset, end offset, first log time, last log time) of every chunk."""
    from mcap.reader import make_reader
    with open(path, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    return sorted((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length,
                   c.message_start_time, c.message_end_time) for c in summary.chunk_indexes)


def record_ends(path):
    """End offset and log time of every top-level message record (mcap record framing)."""
    data = path.read_bytes()
    pos, ends = 8, []
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if opcode == 0x05:
            ends.append((pos + 9 + length, struct.unpack_from('<Q', data, pos + 9 + 6)[0]))
        pos += 9 + length
        if opcode == 0x0F:
            break
    return ends


def recovered(path):
    """Return what our reader hands out: {topic: (log times, payloads)}, and the notices."""
    with open_bag(path) as source:
        out = {}
        for topic in source.topics:
            raw = source.read(topic)
            out[topic] = (list(raw.log_time), [raw.payload(i) for i in range(len(raw))])
        return out, list(source.notices)


def assert_recovers(cut_file, messages, kept_times):
    expected = {}
    for topic, log_time, payload in sorted(messages, key=lambda m: (m[1], m[0])):
        if log_time in kept_times:
            times, payloads = expected.setdefault(topic, ([], []))
            times.append(log_time)
            payloads.append(payload)
    try:
        found, notices = recovered(cut_file)
    except BagError as exc:
        assert not kept_times, f'{len(kept_times)} messages lost: {exc}'
        assert '\n' not in str(exc) and 'truncated' in str(exc)
        return
    assert any('truncated or was not closed' in n for n in notices)
    got = {topic: value for topic, value in found.items() if value[0]}
    assert set(got) == set(expected)
    for topic, (times, payloads) in expected.items():
        assert got[topic][0] == times, topic
        assert got[topic][1] == payloads, topic


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_mcap_cut_anywhere_keeps_every_complete_chunk(scenario, tmp_path, compression):
    path = bf.write_mcap_file(tmp_path / 'full' / 'run.mcap',
                              [scenario.reference, scenario.measured], compression=compression)
    data = path.read_bytes()
    messages = full_messages(path)
    spans = chunk_spans(path)
    assert len(spans) >= 8  # small chunks: many boundaries to cut at
    rng = np.random.default_rng(7)
    cuts = {9, 20, 60, len(data) - 1, len(data) - 30, spans[-1][1] + 3}
    for _, end, _, _ in spans:
        cuts |= {end - 1, end, end + 5}
    cuts |= set(rng.integers(9, len(data), size=12).tolist())
    cut_file = tmp_path / 'cut.mcap'
    for cut in sorted(cuts):
        cut_file.write_bytes(data[:cut])
        kept = {m[1] for m in messages if any(
            end <= cut and first <= m[1] <= last for _, end, first, last in spans)}
        assert_recovers(cut_file, messages, kept)


def test_unchunked_mcap_cut_keeps_every_complete_record(scenario, tmp_path):
    path = bf.write_mcap_file(tmp_path / 'plain' / 'run.mcap',
                              [scenario.reference, scenario.measured], compression='none',
                              chunked=False)
    data = path.read_bytes()
    messages = full_messages(path)
    ends = record_ends(path)
    cut_file = tmp_path / 'cut.mcap'
    rng = np.random.default_rng(11)
    for cut in sorted(set(rng.integers(100, len(data), size=10).tolist())
                      | {ends[500][0], ends[500][0] + 1}):
        cut_file.write_bytes(data[:cut])
        assert_recovers(cut_file, messages, {t for end, t in ends if end <= cut})


def test_unclosed_mcap_evaluates_with_a_notice(scenario, tmp_path, capsys):
    path = bf.write_mcap_file(tmp_path / 'full' / 'run.mcap',
                              [scenario.reference, scenario.measured])
    spans = chunk_spans(path)
    data = path.read_bytes()
    cut = tmp_path / 'killed.mcap'
    cut.write_bytes(data[:spans[5][1] + 100])  # six complete chunks, the seventh cut
    evaluation = evaluate_bag(cut, reference=REFERENCE, measured=MEASURED)
    last = spans[5][3]
    measured_times = np.array([ns for ns, _ in scenario.measured.messages])
    kept = (measured_times <= last)[scenario.evaluated]
    # Every recovered measurement is scored as in the intact bag.
    assert_allclose(evaluation.aligned.error, scenario.expected_error[:kept.sum()], rtol=0,
                    atol=1e-15)
    assert any('read by scanning' in n and 'complete chunk' in n for n in evaluation.notices)
    assert main(['evaluate', str(cut), '--reference', REFERENCE, '--measured', MEASURED]) == 0
    assert 'truncated or was not closed' in capsys.readouterr().err


def write_sqlite_script(folder, rows_a, rows_b, mode):
    """Return a writer script: it commits ``rows_a``, leaves ``rows_b`` uncommitted, dies."""
    data = folder / 'rows.pickle'
    data.write_bytes(pickle.dumps((rows_a, rows_b)))
    return textwrap.dedent(f"""
        import os, pickle, sqlite3
        rows_a, rows_b = pickle.loads(open({str(data)!r}, 'rb').read())
        db = sqlite3.connect({str(folder / 'run_0.db3')!r}, isolation_level=None)
        db.execute('PRAGMA journal_mode={mode}')
        db.execute('PRAGMA cache_size=2')  # spill uncommitted pages into the file
        db.executescript('''
            CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
            INSERT INTO schema VALUES (3, 'humble');
            CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL,
                                type TEXT NOT NULL, serialization_format TEXT NOT NULL,
                                offered_qos_profiles TEXT NOT NULL);
            CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
                                  timestamp INTEGER NOT NULL, data BLOB NOT NULL);
            INSERT INTO topics VALUES (1, '{REFERENCE}', 'sensor_msgs/msg/JointState', 'cdr', '');
            INSERT INTO topics VALUES (2, '{MEASURED}', 'sensor_msgs/msg/JointState', 'cdr', '');
        ''')
        db.execute('BEGIN')
        db.executemany('INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)',
                       rows_a)
        db.execute('COMMIT')
        db.execute('BEGIN')
        db.executemany('INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)',
                       rows_b)
        os._exit(0)  # killed: no COMMIT, no close, no checkpoint
    """)


def encoded_rows(scenario):
    topics = [scenario.reference, scenario.measured]
    encoders = bf._encoders(topics, {bf.JOINT_STATE: bf.definition(bf.jazzy_store(),
                                                                   bf.JOINT_STATE)})
    rows = [(index + 1, ns, bytes(encoders[topic.msgtype](message)))
            for ns, index, topic, message in bf._time_ordered(topics)]
    return rows


@pytest.mark.parametrize('mode, sidecar', [('WAL', '-wal'), ('DELETE', '-journal')])
def test_sqlite_left_open_by_a_dead_writer(scenario, tmp_path, mode, sidecar):
    rows = encoded_rows(scenario)
    half = len(rows) // 2
    folder = tmp_path / 'killed'
    folder.mkdir()
    script = write_sqlite_script(folder, rows[:half], rows[half:], mode)
    subprocess.run([sys.executable, '-c', script], check=True)
    (folder / 'rows.pickle').unlink()
    db = folder / 'run_0.db3'
    assert (folder / ('run_0.db3' + sidecar)).exists()  # what the dead writer left
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    found, notices = recovered(folder)
    assert any('no metadata.yaml' in n for n in notices)
    assert any(('write-ahead log' if mode == 'WAL' else 'hot journal') in n for n in notices)
    committed = rows[:half]
    for topic_id, topic in ((1, REFERENCE), (2, MEASURED)):
        mine = [r for r in committed if r[0] == topic_id]
        assert found[topic][0] == [r[1] for r in mine]
        assert found[topic][1] == [r[2] for r in mine]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # left untouched
    assert db.exists()


def test_sqlite_without_metadata_evaluates_like_the_closed_bag(scenario, tmp_path):
    bag = bf.write_rosbags_bag(tmp_path / 'closed', [scenario.reference, scenario.measured],
                               storage='sqlite3', version=8)
    intact = evaluate_bag(bag, reference=REFERENCE, measured=MEASURED)
    copy = shutil.copytree(bag, tmp_path / 'unclosed')
    os.remove(copy / 'metadata.yaml')
    evaluation = evaluate_bag(copy, reference=REFERENCE, measured=MEASURED)
    assert any('no metadata.yaml' in n for n in evaluation.notices)
    assert evaluation.result.signals == intact.result.signals
    assert_array_equal(evaluation.aligned.times_ns, intact.aligned.times_ns)


def test_rosbags_writer_killed(tmp_path):
    """The project recorder's writer (rosbags' Writer, BagWriter), killed: its chunks count."""
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {os.path.dirname(os.path.abspath(__file__))!r})
        import bag_fixtures as bf
        from rosbags.rosbag2 import StoragePlugin
        from flexarm_control.evaluation.storage.mcap_writer import BagWriter
        scenario = bf.setpoint_scenario(samples=12000)
        store = bf.jazzy_store()
        writer = BagWriter({str(tmp_path / 'killed')!r}, version=9,
                           storage_plugin=StoragePlugin.MCAP)
        writer.open()
        topics = [scenario.reference, scenario.measured]
        connections = [writer.add_connection(t.name, t.msgtype, typestore=store)
                       for t in topics]
        for ns, index, topic, message in bf._time_ordered(topics):
            writer.write(connections[index], ns, store.serialize_cdr(
                bf._to_object(store, topic.msgtype, message), topic.msgtype))
        os._exit(0)  # SIGKILL-like: no close, no footer, no metadata.yaml
    """)
    subprocess.run([sys.executable, '-c', script], check=True)
    scenario = bf.setpoint_scenario(samples=12000)
    store = bf.jazzy_store()
    written = [(topic.name, ns, bytes(store.serialize_cdr(
        bf._to_object(store, topic.msgtype, message), topic.msgtype)))
        for ns, _, topic, message in bf._time_ordered([scenario.reference, scenario.measured])]
    found, notices = recovered(tmp_path / 'killed')
    assert any('no metadata.yaml' in n for n in notices)
    assert any('read by scanning' in n for n in notices)
    count = sum(len(times) for times, _ in found.values())
    # Everything but the chunk being filled (rosbags closes chunks at 1 MiB) comes back,
    # in the order written, byte for byte.
    prefix = written[:count]
    assert count > len(written) - (1 << 20) // 150 > 0
    for topic in (REFERENCE, MEASURED):
        mine = [(ns, payload) for name, ns, payload in prefix if name == topic]
        assert found[topic][0] == [ns for ns, _ in mine]
        assert found[topic][1] == [payload for _, payload in mine]
