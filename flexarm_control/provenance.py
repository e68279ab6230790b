"""
Where a result came from: code version, Python and numpy, and numpy's SIMD dispatch.

A simulated number can depend on the CPU in its last bits (numpy's AVX-512 and AVX2
kernels round transcendental functions differently) and a friction plant amplifies that;
every results JSON therefore records :func:`provenance` so that a number can be traced to
the machine and the code that made it.
"""

import functools
import os
import platform
import subprocess
import sys

__all__ = ['provenance', 'simd_dispatch', 'code_version']

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def simd_dispatch():
    """
    Return numpy's SIMD levels as ``numpy.show_runtime()`` names them.

    Returns
    -------
    dict
        ``baseline`` (compiled in), ``found`` (dispatch targets this CPU runs, in
        ascending order, less any disabled with ``NPY_DISABLE_CPU_FEATURES``) and
        ``not_found``.

    """
    try:
        from numpy._core._multiarray_umath import (
            __cpu_baseline__, __cpu_dispatch__, __cpu_features__)
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import (
            __cpu_baseline__, __cpu_dispatch__, __cpu_features__)
    found = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return {'baseline': list(__cpu_baseline__), 'found': found,
            'not_found': [f for f in __cpu_dispatch__ if f not in found]}


@functools.lru_cache(maxsize=1)
def code_version():
    """
    Return the code's version: the git commit of a checkout, else the package version.

    Returns
    -------
    dict
        ``git_commit`` (with ``git_dirty``: uncommitted changes to tracked files) where the
        package runs from a git work tree (a ``--symlink-install`` build does), and
        ``package_version`` (the installed distribution's, where installed).

    """
    out = {}
    try:
        from importlib.metadata import version
        out['package_version'] = version('flexarm_control')
    except Exception:  # noqa: B902 - not installed as a distribution (a source tree)
        out['package_version'] = None
    source = os.path.realpath(_PACKAGE_DIR)
    try:
        commit = subprocess.run(['git', '-C', source, 'rev-parse', 'HEAD'],
                                capture_output=True, text=True, timeout=10)
        if commit.returncode == 0:
            out['git_commit'] = commit.stdout.strip()
            status = subprocess.run(
                ['git', '-C', source, 'status', '--porcelain', '--untracked-files=no'],
                capture_output=True, text=True, timeout=10)
            out['git_dirty'] = bool(status.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass  # no git: the package version says it
    return out


def provenance():
    """
    Return what a results JSON records of its origin.

    Returns
    -------
    dict
        ``code`` (:func:`code_version`), ``python``, ``numpy``, ``platform``
        (``machine``, ``processor`` where known) and ``numpy_simd`` (:func:`simd_dispatch`,
        with ``NPY_DISABLE_CPU_FEATURES`` where set).

    """
    import numpy
    simd = simd_dispatch()
    disabled = os.environ.get('NPY_DISABLE_CPU_FEATURES')
    if disabled:
        simd['disabled'] = disabled
    return {'code': dict(code_version()), 'python': sys.version.split()[0],
            'numpy': numpy.__version__,
            'platform': {'system': platform.system(), 'machine': platform.machine(),
                         'processor': _cpu_model()},
            'numpy_simd': simd}


@functools.lru_cache(maxsize=1)
def _cpu_model():
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as stream:
            for line in stream:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None
