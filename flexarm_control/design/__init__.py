"""
Controller design procedures (no ROS): plant parameters in, controller coefficients out.

Each design module offers pure functions and a ``register_cli(subparsers)`` that adds its
``flexarm design <name>`` sub-command (made by :func:`add_design_parser`; ``subparsers`` is
the ``argparse._SubParsersAction`` that ``add_subparsers`` returned).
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


def _one_line_error(parser, message):
    parser.exit(2, f'{parser.prog}: error: {message}\n')


def add_design_parser(subparsers, name, summary, description):
    """
    Add and return the parser of ``flexarm design <name>``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The collection returned by ``add_subparsers``.
    name, summary, description : str
        The sub-command, its line in ``flexarm design --help`` and its own help text.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose errors are one line on stderr and exit code 2.

    """
    parser = subparsers.add_parser(name, help=summary, description=description)
    parser.error = _one_line_error.__get__(parser)
    return parser
