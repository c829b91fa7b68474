"""The optional dependencies of the commands, checked before any work is done.

``pip install quadshield`` gives the environments, the shield and the MPC; the extras add what
some commands need: ``plots`` (matplotlib: the paper's figures, the bench's PNGs), ``sb3``
(stable-baselines3 and TensorBoard: ``quadshield train``, ``sb3:`` policies, ``quadshield.sb3``)
``bench`` (OSQP and SciPy: ``quadshield bench mpc``), ``pettingzoo`` (``quadshield.airspace``'s
``ParallelEnv``) and ``sbx`` (sbx, SB3's JAX port: ``quadshield
train --backend sbx``), ``ray`` (Ray Tune and RLlib: ``quadshield sweep``, ``quadshield train
--backend rllib``). ``quadshield[all]`` has every one but ``sbx`` (JAX is a large download
that the default backend does not need), nor ``ray`` (whose RLlib pins an older Gymnasium).
"""

from __future__ import annotations

import importlib.util

#: The modules each extra provides (the import names, not the PyPI names).
EXTRAS: dict[str, tuple[str, ...]] = {
    "plots": ("matplotlib",),
    "sb3": ("stable_baselines3", "tensorboard", "tqdm", "rich"),
    "bench": ("osqp", "scipy"),
    "sbx": ("sbx",),
    "ray": ("ray", "torch"),
    "pettingzoo": ("pettingzoo",),
}


class MissingDependency(ImportError):
    """A command's optional dependency is not installed; the message names the extra."""


def require(what: str, extra: str, modules: tuple[str, ...] | None = None) -> None:
    """Raises :class:`MissingDependency` naming ``extra`` unless every module of it (or only
    ``modules`` of it) can be imported; ``what`` is who needs them (``quadshield train``)."""
    absent = [m for m in modules or EXTRAS[extra] if importlib.util.find_spec(m) is None]
    if absent:
        raise MissingDependency(
            f"`{what}` needs {', '.join(absent)}; install it with pip install 'quadshield[{extra}]'"
        )
