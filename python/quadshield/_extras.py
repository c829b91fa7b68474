"""The optional dependencies of the commands, checked before any work is done.

``pip install quadshield`` gives the environments, the shield and the MPC; the extras add what
some commands need: ``plots`` (matplotlib: the paper's figures, the bench's PNGs), ``sb3``
(stable-baselines3 and TensorBoard: ``quadshield train``, ``sb3:`` policies, ``quadshield.sb3``)
and ``bench`` (OSQP and SciPy: ``quadshield bench mpc``). ``quadshield[all]`` has every one.
"""

from __future__ import annotations

import importlib.util

#: The modules each extra provides (the import names, not the PyPI names).
EXTRAS: dict[str, tuple[str, ...]] = {
    "plots": ("matplotlib",),
    "sb3": ("stable_baselines3", "tensorboard", "tqdm", "rich"),
    "bench": ("osqp", "scipy"),
}


class MissingDependency(ImportError):
    """A command's optional dependency is not installed; the message names the extra."""


def missing(extra: str) -> list[str]:
    """The modules of ``extra`` that cannot be imported here."""
    return [m for m in EXTRAS[extra] if importlib.util.find_spec(m) is None]


def require(command: str, extra: str) -> None:
    """Raises :class:`MissingDependency` unless every module of ``extra`` is installed."""
    absent = missing(extra)
    if absent:
        raise MissingDependency(
            f"`quadshield {command}` needs {', '.join(absent)}; install it with "
            f"pip install 'quadshield[{extra}]'"
        )
