"""
Where a run, study or launch writes: a fresh timestamped folder, or a named one.

As ``ros2 bag record`` does, an output that was not named gets a time stamp
(``results/<stem>-YYYYmmdd-HHMMSS``; a second one in the same second gets ``-2``, ``-3``,
...), so running the same thing twice is normal. A *named* output that exists already (and
is not an empty folder) is refused, in one line that names the knob of the interface in use
(``--output`` for the CLI, ``output:=`` for a launch file), unless the caller overwrites it
(``--overwrite`` / ``overwrite:=true``) or resumes into it (``--resume``, studies).
"""

import datetime
import os

__all__ = ['STAMP_FORMAT', 'OutputFolderError', 'output_folder', 'stamp']

#: The time stamp of an unnamed output folder, everywhere (CLI, studies, launch files).
STAMP_FORMAT = '%Y%m%d-%H%M%S'


class OutputFolderError(ValueError):
    """A named output folder cannot be used as asked (the message says why and what to do)."""


def stamp(now=None):
    """Return the time stamp of an unnamed output folder (local time, :data:`STAMP_FORMAT`)."""
    return (now or datetime.datetime.now()).strftime(STAMP_FORMAT)


def output_folder(named, stem, knob='--output', overwrite_knob='--overwrite', overwrite=False,
                  resume=False, parent='results', now=None):
    """
    Return the folder to write into, created.

    Parameters
    ----------
    named : str or None
        The folder the user named (empty or None: a fresh timestamped one under ``parent``).
    stem : str
        Name of the unnamed folder before its time stamp (e.g. the experiment's name).
    knob, overwrite_knob : str
        How the user names an output and asks to overwrite it in the interface in use, for
        the message (``'--output'``/``'--overwrite'``; ``'output:='``/``'overwrite:=true'``).
    overwrite : bool
        Use a named folder that exists; what the run writes replaces what is there.
    resume : bool
        Use a named folder that exists, keeping what is there (a study skips the runs whose
        results exist).
    parent : str
        Where unnamed folders go.
    now : datetime.datetime, optional
        The time of the stamp (tests).

    Returns
    -------
    str
        The folder's path (it exists when this returns).

    Raises
    ------
    OutputFolderError
        If ``named`` is a file, exists as a non-empty folder without ``overwrite`` or
        ``resume``, or cannot be created.

    """
    if not named:
        base = os.path.join(parent, f'{stem}-{stamp(now)}')
        path, n = base, 1
        while os.path.lexists(path):
            n += 1
            path = f'{base}-{n}'
        _make(path, knob)
        return path
    if os.path.isdir(named) and os.listdir(named) and not (overwrite or resume):
        raise OutputFolderError(f'{named} exists already; choose another {knob}, or add '
                                f'{overwrite_knob} to replace what it holds')
    _make(named, knob)
    return named


def _make(path, knob):
    # The one place that says what is wrong with a path (a file where the folder goes, a
    # file on the way, no permission): flexarm_control.user_errors.
    from flexarm_control.user_errors import make_output_folder, UsageError
    try:
        make_output_folder(path)
    except UsageError as exc:
        raise OutputFolderError(f'{exc}; choose another {knob}') from None
