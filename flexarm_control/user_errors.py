"""
A user's mistake at the edges (a path, a file) said in one line, without Python's names.

Every executable turns the exceptions of the file system into one line naming the path and
what is wrong with it (:func:`describe_os_error`), as ``ros2 bag`` and the ``ros2`` CLI
do ("Output folder 'x' already exists."), instead of a traceback or an exception's repr.
ROS-free: the ``flexarm`` command and the nodes share it.
"""

import errno
import os

# errno -> what it means for a path a user gave.
_REASONS = {
    errno.ENOENT: 'does not exist',
    errno.EACCES: 'permission denied',
    errno.EPERM: 'permission denied',
    errno.EEXIST: 'exists already',
    errno.EISDIR: 'is a folder, not a file',
    errno.ENOSPC: 'no space left on the device',
    errno.EROFS: 'is on a read-only file system',
    errno.ENAMETOOLONG: 'name too long',
    errno.ELOOP: 'too many levels of symbolic links',
    errno.EDQUOT: 'disk quota exceeded',
}


class UsageError(ValueError):
    """A user's mistake in an argument, a parameter or a file named by one (exit code 2)."""


def _as_given(path, given):
    """Return ``path`` relative or absolute as the user wrote ``given``."""
    return os.path.abspath(path) if os.path.isabs(os.fspath(given)) else os.path.relpath(path)


def _file_on_the_way(path):
    """Return the first ancestor of ``path`` that exists and is not a folder, or None."""
    parts = os.path.normpath(os.path.abspath(path)).split(os.sep)
    for i in range(2, len(parts)):
        prefix = os.sep.join(parts[:i]) or os.sep
        if os.path.exists(prefix) and not os.path.isdir(prefix):
            return prefix
        if not os.path.exists(prefix):
            return None
    return None


def _missing_ancestor(path):
    """Return the first ancestor of ``path`` that does not exist, or None."""
    parts = os.path.normpath(os.path.abspath(path)).split(os.sep)
    for i in range(2, len(parts)):
        prefix = os.sep.join(parts[:i])
        if not os.path.lexists(prefix):
            return prefix
    return None


def describe_path_problem(path, error):
    """
    Return what is wrong with ``path`` given the ``errno`` of an operation on it.

    Parameters
    ----------
    path : str or os.PathLike
        The path as the user gave it (named in the text as given).
    error : int
        An ``errno`` value.

    Returns
    -------
    str
        E.g. ``"out/bag: out is a file, not a folder"``.

    """
    path = os.fspath(path)
    if error == errno.ENOTDIR:
        blocker = _file_on_the_way(path)
        if blocker is not None:
            return f'{path}: {_as_given(blocker, path)} is a file, not a folder'
        return f'{path}: is not a folder'
    if error == errno.ENOENT:
        missing = _missing_ancestor(path)
        if missing is not None and os.path.abspath(missing) != os.path.abspath(path):
            return f'{path}: folder {_as_given(missing, path)} does not exist'
        return f'{path}: does not exist'
    if error in (errno.EACCES, errno.EPERM):
        return f'{path}: permission denied'
    reason = _REASONS.get(error)
    if reason is None:
        reason = os.strerror(error).lower() if error else 'cannot be used'
    return f'{path}: {reason}'


def describe_os_error(exc, path=None):
    """
    Return an ``OSError`` as one line naming the path and what is wrong with it.

    Parameters
    ----------
    exc : OSError
        The error (its ``filename`` is used unless ``path`` is given).
    path : str, optional
        The path the user gave, named instead of the one the error carries (a library
        may have failed on a file inside it).

    """
    target = path if path is not None else (exc.filename or exc.filename2)
    if target is None:
        return exc.strerror or str(exc)
    return describe_path_problem(target, exc.errno or 0)


def check_output_folder(path, what='output folder'):
    """
    Raise :class:`UsageError` if ``path`` cannot be (or become) a folder to write into.

    A missing folder is fine (it is created, with its parents, as ``ros2 bag record -o``
    does); a regular file there, a file on the way, or a folder without write permission
    are refused with one line.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        if not os.access(path, os.W_OK | os.X_OK):
            raise UsageError(f'{what} {path}: permission denied (not writable)')
        return
    if os.path.lexists(path):
        raise UsageError(f'{what} {path}: is a file, not a folder')
    blocker = _file_on_the_way(path)
    if blocker is not None:
        raise UsageError(f'{what} {path}: {_as_given(blocker, path)} is a file, not a folder')
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.isdir(parent):
        parent = os.path.dirname(parent)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f'{what} {path}: permission denied (cannot create it in '
                         f'{_as_given(parent, path)})')


def make_output_folder(path, what='output folder'):
    """Create ``path`` (and its parents) or raise :class:`UsageError` in one line."""
    check_output_folder(path, what)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise UsageError(f'{what} {describe_os_error(exc, path)}') from None


def check_output_file(path, what='output file'):
    """
    Raise :class:`UsageError` if the file ``path`` cannot be written (before the work).

    Its folder must exist (as for any file a shell redirection writes), ``path`` must not
    be a folder, and an existing file must be writable.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        raise UsageError(f'{what} {path}: is a folder, not a file')
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        blocker = _file_on_the_way(path)
        if blocker is not None:
            raise UsageError(f'{what} {path}: {_as_given(blocker, path)} is a file, not a '
                             'folder')
        raise UsageError(f'{what} {path}: folder {_as_given(parent, path)} does not exist')
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise UsageError(f'{what} {path}: permission denied (not writable)')
    if not os.path.exists(path) and not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f'{what} {path}: permission denied (cannot create it in '
                         f'{_as_given(parent, path)})')
