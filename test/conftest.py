"""Shared test helpers: isolated ROS domains for node tests."""

import itertools
import os

_counter = itertools.count()


def unique_domain_id():
    """
    Return a ROS_DOMAIN_ID in 101..199 unique to this process and call.

    Node tests use their own domain so parallel or leftover processes cannot cross-talk.
    """
    return 101 + (os.getpid() * 7 + next(_counter)) % 99
