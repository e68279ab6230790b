"""
ROS-free evaluation of tracking: one pipeline for every bag and for the plain loop.

Read (:mod:`.bag_source`, :mod:`.joint_series`), align (:mod:`.alignment`), score
(:mod:`.metrics`), report (:mod:`.report`); :mod:`.pipeline` runs them
(:func:`~.pipeline.evaluate_bag`, :func:`~.pipeline.evaluate_recording`).

The names below are loaded on first use (PEP 562): the recorder, the player and the
command line import submodules of this package (``typestore``, ``bag_source``) and must
not pay for the metrics' and plots' imports (scipy.signal, matplotlib: seconds a process).
"""

import importlib

#: Where each public name lives.
_SOURCES = {
    '.metrics': ('CHATTERING_KEY', 'chattering_index', 'EI_MAX_RATIO', 'ENCODER_STEP_RAD',
                 'error_in_steps', 'error_statistics', 'ErrorStats', 'evaluate_tracking',
                 'EvaluationResult', 'PATH_SIGNAL', 'score'),
    '.path_error': ('clean_polyline', 'is_closed_polyline', 'signed_path_distance'),
    '.report': ('format_table', 'plot_tracking', 'write_csv', 'write_json', 'write_markdown'),
}
_MODULE_OF = {name: module for module, names in _SOURCES.items() for name in names}

__all__ = sorted(_MODULE_OF)


def __getattr__(name):
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # the next lookup is a plain global
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
