"""Kept for law files written against the old layout (``from teleop_live.params import param,
check_params``): this name is :mod:`teleop_live.core.params` itself, the same module object."""

import sys

from teleop_live.core import params as _params

sys.modules[__name__] = _params
