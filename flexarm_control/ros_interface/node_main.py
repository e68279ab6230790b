"""The Jazzy ``main`` pattern shared by every flexarm node executable."""

import rclpy
from rclpy.executors import ExternalShutdownException

from flexarm_control.ros_interface.parameters import ParameterError


def run_node(node_factory, name, args=None, spin=rclpy.spin, errors=(), error_code=2):
    """
    Init, build the node, spin it, and always clean up; return the exit code.

    Parameters
    ----------
    node_factory : callable
        Returns the node (its constructor validates the parameters).
    name : str
        Logger name for errors raised before the node exists.
    args : list of str, optional
        Command-line arguments for ``rclpy.init``.
    spin : callable(node)
        How to run the node (default ``rclpy.spin``).
    errors : tuple of exception types
        Besides :class:`ParameterError`, errors reported as one line with ``error_code``.
    error_code : int
        Exit code for a refused parameter or one of ``errors``.

    Returns
    -------
    int
        0, or ``error_code`` after a logged, one-line error. A node with a ``close()``
        method has it called before it is destroyed (the recorder closes its bag).

    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_factory()
        spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError,) + tuple(errors) as exc:
        rclpy.logging.get_logger(name).fatal(str(exc))
        code = error_code
    finally:
        if node is not None:
            if hasattr(node, 'close'):
                node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
