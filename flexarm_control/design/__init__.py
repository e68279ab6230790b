"""
Controller design procedures (no ROS): plant parameters in, controller coefficients out.

Each design module offers pure functions and a ``register_cli(subparsers)`` that adds its
``flexarm design <name>`` sub-command.
"""

import importlib

#: Modules with a ``register_cli``. ``flexarm design ptc`` needs the CMM plant model, so it
#: is :mod:`flexarm_control.experiments.cmm_design`'s, which ``flexarm`` adds itself.
DESIGN_MODULES = ('flexarm_control.design.gpi_design',)


def register_cli(subparsers):
    """Add every design module's sub-command to ``flexarm design``."""
    for name in DESIGN_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register_cli(subparsers)
