"""
The studies' experiments: definitions, the plain loop and the ROS run.

:data:`STUDIES` maps a study's command-line name to its module; each module fills in the
interface of :mod:`flexarm_control.experiments.study` (``experiments()``,
``evaluate(experiment, recording)``, ``tables``, ``figures``, ...), which
:func:`flexarm_control.experiments.study.run_study` runs (``flexarm study NAME``).
"""

import importlib

STUDIES = {
    'flywheel': 'flexarm_control.experiments.flywheel_study',
    'flexible-arm': 'flexarm_control.experiments.flexible_arm',
    'cmm': 'flexarm_control.experiments.cmm',
    'arm6': 'flexarm_control.experiments.arm6',
}

#: What a study's runs import beyond its module (MuJoCo, imported when a plant is built): a
#: local cluster's fork server imports it, once, before the first run (:func:`worker_modules`).
WORKER_IMPORTS = {'arm6': ('mujoco', 'flexarm_plants.mujoco_plant')}


def worker_modules(studies):
    """
    Return what a local cluster's workers import before the runs of these studies.

    Each study's module, what its runs import (:data:`WORKER_IMPORTS`) and pyplot (every
    study draws figures; nothing for no study), from the command-line names alone:
    ``flexarm study`` starts the workers' fork server with them before it imports anything
    else (:func:`flexarm_control.cluster.engine.start_worker_server`).
    """
    names = []
    for study in studies:
        names += [STUDIES[study], *WORKER_IMPORTS.get(study, ())]
    return names + ['matplotlib.pyplot'] if names else []


def study_module(study):
    """Import a study's module by its command-line name (or its ``Experiment.study``)."""
    name = STUDIES.get(study) or STUDIES.get(study.replace('_', '-'))
    if name is None:
        raise ValueError(f'unknown study {study!r}; valid: {", ".join(STUDIES)}')
    return importlib.import_module(name)


def available_studies():
    """Return the study names whose module is present."""
    out = []
    for study, name in STUDIES.items():
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        out.append(study)
    return out


def all_experiments():
    """Return every experiment of every study, by name."""
    out = {}
    for study in available_studies():
        out.update(study_module(study).experiments())
    return out


def get_experiment(name):
    """Look an experiment of any study up by name (ValueError listing the valid names)."""
    from flexarm_control.experiments.runner import lookup
    return lookup(all_experiments(), name)
