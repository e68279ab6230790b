"""
What a bag player plays, decided without ROS: topics, names, QoS and the schedule.

:func:`open_playback` opens a bag with the one reader (:mod:`.bag_source`: every storage,
version and compression the evaluator reads), picks the topics (all, or those named,
minus those excluded), applies remappings and reads the QoS the recorded publishers
offered (``offered_qos_profiles``) into a :class:`RecordedQos` per topic.
:meth:`Playback.messages` then streams ``(receive time, topic index, payload)`` in
receive-time order from a start offset on, and :func:`due_seconds` says when, on the wall
clock, a message is due at a rate factor. The player node
(:mod:`flexarm_control.nodes.bag_player`) only turns this into publishers and sleeps.
"""

from dataclasses import dataclass
import os

import numpy as np

from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.closing import ClosedOnExit
from flexarm_control.evaluation.errors import BagError, one_line

__all__ = ['Playback', 'PlayedTopic', 'RecordedQos', 'open_playback', 'parse_remaps',
           'due_seconds', 'recorded_qos']


@dataclass(frozen=True)
class RecordedQos:
    """
    The QoS a topic is played with.

    Attributes
    ----------
    reliable : bool
    transient_local : bool
    depth : int
        History depth (0: keep all).
    source : str
        ``'bag'`` (the offered profiles), or why a default was taken.

    """

    reliable: bool = True
    transient_local: bool = False
    depth: int = 0
    source: str = 'default'


@dataclass(frozen=True)
class PlayedTopic:
    """One topic as played: its name in the bag and in the graph, its type and QoS."""

    name: str
    output: str
    msgtype: str
    count: int
    qos: RecordedQos


def parse_remaps(remaps):
    """
    Parse ``FROM:=TO`` remappings.

    Returns
    -------
    dict of str to str

    Raises
    ------
    ValueError
        An entry without ``:=`` or with an empty side.

    """
    out = {}
    for entry in remaps or ():
        source, sep, target = str(entry).partition(':=')
        if not sep or not source.strip() or not target.strip():
            raise ValueError(f'remap {entry!r} must be FROM:=TO')
        out[source.strip()] = target.strip()
    return out


def recorded_qos(profiles, latched=False):
    """
    Combine the offered QoS profiles of a topic's recorded publishers into one.

    As ``ros2 bag play`` does: reliable when every publisher was, transient local when
    every one was, the deepest history (keep-all wins). Without profiles the player's
    default applies (reliable, keep-all, volatile; transient local for ``latched``).

    Parameters
    ----------
    profiles : sequence
        ``TopicInfo.offered_qos_profiles``: YAML text or lists, as the bag stores them.
    latched : bool
        The default for a topic the bag says nothing about.

    """
    from rosbags.rosbag2.metadata import parse_qos
    parsed = []
    for entry in profiles or ():
        try:
            parsed += parse_qos(entry)
        except Exception:  # noqa: B902 - a bad profile only costs the recorded QoS
            continue
    if not parsed:
        return RecordedQos(True, bool(latched), 1 if latched else 0,
                           'latched default' if latched else 'default')

    def value(policy):
        return int(getattr(policy, 'value', policy))
    reliable = all(value(q.reliability) == 1 for q in parsed)
    transient = all(value(q.durability) == 1 for q in parsed)
    keep_all = any(value(q.history) == 2 for q in parsed)
    depth = 0 if keep_all else max(max(int(q.depth) for q in parsed), 1)
    return RecordedQos(reliable, transient, depth, 'bag')


def due_seconds(log_time_ns, first_ns, rate):
    """
    Return when a message is due, in wall seconds after the start (0 with rate 0).

    Parameters
    ----------
    log_time_ns : int
        The message's receive time in the bag.
    first_ns : int
        Receive time played first (the start offset included).
    rate : float
        Rate factor (2: twice as fast; 0: as fast as possible).

    """
    if rate <= 0:
        return 0.0
    return (int(log_time_ns) - int(first_ns)) * 1e-9 / rate


class Playback(ClosedOnExit):
    """
    An open bag, ready to be played (use as a context manager).

    Attributes
    ----------
    topics : list of PlayedTopic
    first_ns, last_ns : int
        Receive times of the first and last message of the bag (all topics).
    notices : list of str

    """

    def __init__(self, source, topics, start_offset):
        self.source = source
        self.topics = topics
        self.start_offset = float(start_offset)
        self.notices = list(source.notices)
        self.first_ns = None
        self.last_ns = None

    def messages(self):
        """
        Yield ``(log_time_ns, topic index, payload)`` from the start offset on, in order.

        Batches of a chunk are handed out as numpy arrays; iterating here costs one Python
        step per message, which the player needs anyway to publish it.
        """
        names = [t.name for t in self.topics]
        start = None
        for times, which, payloads in self.source.ordered_batches(names):
            if start is None:
                start = int(times[0]) + int(round(self.start_offset * 1e9))
                if self.first_ns is None:
                    self.first_ns = int(times[0])
            if times[-1] < start:
                continue
            skip = int(np.searchsorted(times, start, 'left'))
            yield from zip(times[skip:].tolist(), which[skip:].tolist(), payloads[skip:])

    def time_range(self):
        """Return ``(first, last)`` receive time of the played topics, ns (one pass)."""
        first, last = None, None
        for _, block in self.source.blocks([t.name for t in self.topics]):
            if len(block):
                lo, hi = int(block.log_time.min()), int(block.log_time.max())
                first = lo if first is None else min(first, lo)
                last = hi if last is None else max(last, hi)
        return first, last

    def close(self):
        """Close the bag."""
        self.source.close()


def open_playback(bag_path, topics=None, exclude=(), remaps=None, start_offset=0.0,
                  latched=('/reference_trajectory',), msg_path=None):
    """
    Open a bag for playing.

    Parameters
    ----------
    bag_path : str or os.PathLike
        Bag directory or bare ``.mcap``/``.db3`` file.
    topics : sequence of str, optional
        Topics to play (default: every topic in the bag).
    exclude : sequence of str
        Topics not to play.
    remaps : dict of str to str, optional
        Bag topic name to the name it is published under.
    start_offset : float
        Seconds of the bag skipped at the start (>= 0).
    latched : sequence of str
        Topics played transient-local when the bag records no QoS for them.
    msg_path : str, optional
        Folders of ``.msg`` files (not needed to play; types must be importable).

    Returns
    -------
    Playback

    Raises
    ------
    BagError
        The bag cannot be read, a named topic is not in it, or nothing is left to play.
    ValueError
        A negative start offset.

    """
    if not start_offset >= 0:
        raise ValueError(f'start_offset must be >= 0 s (got {start_offset!r})')
    source = open_bag(bag_path, msg_path)
    try:
        names = list(topics) if topics else sorted(source.topics)
        for name in names:
            source.topic(name)  # a one-line BagError listing the topics present
        for name in list(remaps or {}):
            if name not in source.topics:
                raise BagError(f'remap {name}:={remaps[name]}: bag has no topic {name}')
        names = [n for n in names if n not in set(exclude or ())]
        if not names:
            raise BagError(f'bag {os.fspath(bag_path)!r}: no topic left to play')
        played = []
        for name in names:
            info = source.readable_topic(name, remedy='exclude it')
            played.append(PlayedTopic(name, (remaps or {}).get(name, name), info.msgtype,
                                      info.count if info.count is not None else -1,
                                      recorded_qos(info.offered_qos_profiles,
                                                   name in set(latched or ()))))
        return Playback(source, played, start_offset)
    except BagError:
        source.close()
        raise
    except Exception as exc:  # noqa: B902 - anything else the reader raises is one line
        source.close()
        raise BagError(f'cannot play {os.fspath(bag_path)!r}: {one_line(exc, 200)}') from None
