"""
Container formats of rosbag2: which files a bag has, and the raw messages in them.

:mod:`.metadata` reads ``metadata.yaml`` and finds the storage files of a bag path (a bag
directory, a directory of storage files that was not closed, a bare file);
:mod:`.mcap_file` and :mod:`.sqlite3_file` are the readers, one class per storage, that
list their connections and yield blocks of raw messages (:mod:`.records`). Nothing here
decodes a message: that is :mod:`flexarm_control.evaluation.joint_series` and
:mod:`~flexarm_control.evaluation.cdr_decode`, reached through
:class:`~flexarm_control.evaluation.bag_source.BagSource`.

A new storage is one reader class with the interface of :class:`.mcap_file.McapFile`
(``__init__(path, count_messages)``, ``connections()``, ``blocks(groups)``,
``rosbag2_info()``, ``notices``, ``close()``), its
suffix in :data:`.metadata.STORAGE_SUFFIXES` and its entry in :data:`READERS`.
"""

from flexarm_control.evaluation.storage.mcap_file import McapFile
from flexarm_control.evaluation.storage.sqlite3_file import Sqlite3File

__all__ = ['READERS', 'open_storage_file']

#: rosbag2 storage identifier to its reader class.
READERS = {'mcap': McapFile, 'sqlite3': Sqlite3File}


def open_storage_file(storage, path, count_messages=True):
    """
    Open one storage file of kind ``storage`` (a key of :data:`READERS`).

    ``count_messages=False`` spares a reader that must scan to count (sqlite3) the count,
    where the bag's metadata has it.
    """
    return READERS[storage](path, count_messages=count_messages)
