"""
A bag's ``metadata.yaml``, and which storage files a bag path names.

A bag is a directory with ``metadata.yaml`` and the storage files it lists, a directory
of storage files without ``metadata.yaml`` (a recording that was not closed: its files are
read in their natural order, the ones of the first file's storage), or one bare storage
file (``.mcap`` / ``.db3``, also ``.zstd``-compressed). :func:`locate_storage` tells which,
:func:`compression_mode` how the files are compressed; everything wrong is a
:class:`~flexarm_control.evaluation.errors.BagError` naming the field or the file.
"""

from pathlib import PurePath
import re

from flexarm_control.config_files import yaml_loader
from flexarm_control.evaluation.errors import BagError, one_line

__all__ = ['STORAGE_SUFFIXES', 'check_metadata', 'compression_mode', 'load_yaml',
           'locate_storage', 'read_metadata', 'storage_of']

#: Storage file suffix (before an optional ``.zstd``) to rosbag2 storage identifier.
STORAGE_SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}
#: The newest rosbag2 metadata version this reader knows.
NEWEST_VERSION = 9


def load_yaml(text, where):
    """Return the YAML ``text`` (metadata of ``where``) parsed; a BagError if it is not YAML."""
    import yaml
    try:
        return yaml.load(text, Loader=yaml_loader())
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise BagError(f'{where}: metadata is not valid YAML{at} '
                       f'({one_line(exc.problem or exc.context, 120)})') from None
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        raise BagError(f'{where}: metadata is not valid YAML ({one_line(exc, 120)})') from None


def _natural_key(path):
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', path.name)]


def storage_of(path):
    """Return the storage identifier of a storage file's name, or None."""
    name = path.name[:-len('.zstd')] if path.name.endswith('.zstd') else path.name
    return STORAGE_SUFFIXES.get(PurePath(name).suffix)


# metadata.yaml fields this reader uses, and what rosbag2 writes in them
_METADATA_FIELDS = (
    ('version', int, 'an integer'),
    ('storage_identifier', str, 'a string'),
    ('relative_file_paths', list, 'a list of file names'),
    ('ros_distro', str, 'a string'),
    ('compression_format', str, 'a string'),
    ('compression_mode', str, 'a string'),
    ('message_count', int, 'an integer'),
    ('topics_with_message_count', list, 'a list of topics'),
)


def check_metadata(metadata, where):
    """
    Raise :class:`BagError` saying which field of a bag's metadata has the wrong type.

    rosbag2 refuses such a bag too (yaml-cpp's conversion fails); here the field, what it
    should hold and what it holds are named instead of the exception the first use of it
    would raise. Absent and null fields are left to the reader's defaults.
    """
    if not isinstance(metadata, dict):
        raise BagError(f'{where}: rosbag2_bagfile_information must be a map of fields (got '
                       f'{one_line(repr(metadata), 60)}); the bag\'s metadata is damaged')
    for name, kind, what in _METADATA_FIELDS:
        value = metadata.get(name)
        if value is None:
            continue
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise BagError(f'{where}: {name} must be {what} (got {one_line(repr(value), 60)}); '
                           'the bag\'s metadata is damaged')
    for path in metadata.get('relative_file_paths') or []:
        if not isinstance(path, str):
            raise BagError(f'{where}: relative_file_paths must be a list of file names (got '
                           f'{one_line(repr(path), 60)} in it); the bag\'s metadata is damaged')


def read_metadata(meta_path, notices):
    """
    Return the ``rosbag2_bagfile_information`` of a ``metadata.yaml``, its fields checked.

    A version newer than :data:`NEWEST_VERSION` is read as that version, with a notice
    appended to ``notices``.
    """
    try:
        text = meta_path.read_bytes().decode('utf-8')
    except UnicodeDecodeError as exc:
        raise BagError(f'{meta_path} is not a text file (byte {exc.start} is not UTF-8): '
                       'the bag\'s metadata is damaged') from None
    info = load_yaml(text, meta_path)
    if not isinstance(info, dict) or 'rosbag2_bagfile_information' not in info:
        raise BagError(f'{meta_path} is not rosbag2 metadata '
                       '(no rosbag2_bagfile_information)')
    metadata = info['rosbag2_bagfile_information']
    check_metadata(metadata, meta_path)
    version = metadata.get('version')
    if isinstance(version, int) and version > NEWEST_VERSION:
        notices.append(f'rosbag2 metadata version {version} is newer than this reader knows '
                       f'({NEWEST_VERSION}); reading it as version {NEWEST_VERSION}')
    return metadata


def locate_storage(path, notices):
    """
    Return ``(storage, files, metadata)`` of the bag at ``path`` (a ``pathlib.Path``).

    ``storage`` is ``'mcap'`` or ``'sqlite3'``, ``files`` the storage files in order and
    ``metadata`` the checked ``metadata.yaml`` fields (empty without one). A directory
    without ``metadata.yaml`` appends a notice to ``notices``.
    """
    if not path.exists():
        raise BagError(f'bag {str(path)!r} does not exist')
    metadata = {}
    if path.is_dir():
        meta_path = path / 'metadata.yaml'
        if meta_path.exists():
            metadata = read_metadata(meta_path, notices)
            files = [path / PurePath(name).name
                     for name in metadata.get('relative_file_paths') or []]
            missing = [f.name for f in files if not f.exists()]
            if missing:
                raise BagError(f'bag {str(path)!r} lists files that are missing: '
                               f'{", ".join(missing)}')
            storage = metadata.get('storage_identifier')
            if storage not in STORAGE_SUFFIXES.values():
                raise BagError(f'bag {str(path)!r} uses storage {storage!r}; '
                               f'supported: {", ".join(STORAGE_SUFFIXES.values())}')
            if not files:
                raise BagError(f'bag {str(path)!r}: metadata.yaml lists no storage files')
        else:
            files = sorted((f for f in path.iterdir() if storage_of(f)), key=_natural_key)
            if not files:
                raise BagError(f'{str(path)!r} is not a rosbag2 directory (no metadata.yaml '
                               'and no .mcap/.db3 files)')
            storage = storage_of(files[0])
            files = [f for f in files if storage_of(f) == storage]
            notices.append(f'{path.name} has no metadata.yaml (recording not closed?): '
                           f'reading its {len(files)} {storage} file(s) directly')
    else:
        storage = storage_of(path)
        if storage is None:
            raise BagError(f'{str(path)!r} is not a rosbag2 (expected a bag directory, '
                           'a .mcap or a .db3 file)')
        files = [path]
    return storage, files, metadata


def compression_mode(path, metadata, files):
    """
    Return ``''``, ``'file'`` or ``'message'``: how the bag's storage is zstd-compressed.

    Without ``metadata.yaml`` (or with mode ``none``) files named ``*.zstd`` are compressed
    per file; any other compression format or mode is refused.
    """
    mode = str(metadata.get('compression_mode') or '').strip().lower()
    compression_format = str(metadata.get('compression_format') or '').strip().lower()
    if mode in ('', 'none'):
        mode = 'file' if any(f.name.endswith('.zstd') for f in files) else ''
        compression_format = compression_format or ('zstd' if mode else '')
    if mode and compression_format != 'zstd':
        raise BagError(f'bag {str(path)!r} uses {compression_format!r} compression; '
                       'only zstd is supported')
    if mode not in ('', 'file', 'message'):
        raise BagError(f'bag {str(path)!r}: unknown compression mode {mode!r}')
    return mode
