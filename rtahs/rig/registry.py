"""Rig backends described by what they can do: the one place that names a rig kind.

Everything outside this module asks a backend's capabilities (``backend(kind).hybrid``, ...),
never compares a kind with a string (``tests/rig/test_registry.py`` greps for that). Adding a
backend is one module (its rig class, and optionally a check of a configuration it cannot run)
and one ``Backend`` entry in ``BACKENDS`` below.

Capabilities:

- ``hybrid``: a controller loop closes around the rig (load cells, inertial-force removal,
  Eq. 2.2-2.5): the thesis's RTAHS. False: the model moves on its own (springs), nothing to
  compensate or replay.
- ``parallel_safe``: a process may own one (a simulation); False: the rig is a single physical
  resource (hardware, a server), and a campaign runs its runs one at a time.
- ``stepping``: ``"tick"`` for the ``rig.base.Rig`` protocol (``reset``/``read``/``command`` each
  tick), ``"plan"`` for a rig that solves a whole ``RunPlan`` itself (``rig.base.PlanRig.run``).
- ``compiled``: a stepped rig whose physics is a compiled kernel that the compiled free run
  (``rtahs.execution.run_free``) runs together with the controller when no wall clock paces it.
- ``networked``: the rig is reached over the network at ``rig.remote`` (host, port, timeouts),
  which only such a rig may be given.
- ``benchmark_plant``: the rig is the vRTHS benchmark's actuator and specimen (``rig.vrths``:
  its parameters, which only such a rig may be given); its one DOF is heave.
- ``interlock``: the rig has an abort of its own that the loop must hear after each command
  (``rig.interlock()``: the vRTHS actuator's velocity limit); the rig server's protocol carries
  none, so such a rig is not served.
- ``in_campaigns``: a ``rig.kind`` a campaign may name (``rtahs.config.RigConfig.kind``); the
  replay rig is built from a run folder instead.

What follows from them: ``SERVABLE_KINDS``, the rigs ``rtahs rig-server`` may serve (``--kind``):
stepped tick by tick (the server steps one tick per command), built from a campaign's ``rig:``
block (``in_campaigns``: the configuration travels with each run's ``RESET``), not itself
reached over the network (a server in front of a server is a proxy, not a rig) and without an
interlock of its own (the protocol would lose it).

Backends are named by ``"module:attribute"`` and imported when first built or checked, so this
module imports nothing of rtahs: ``rtahs.config`` takes its list of kinds from here, and
validating a campaign imports no rig until a check runs. Building a rig must not touch hardware
or the network (``rig_limits`` builds one to read its limits): a rig connects in ``reset``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from rtahs.config import RigConfig
    from rtahs.rig.base import PlanRig, Rig, RigLimits
    from rtahs.runplan import RunPlan

Stepping = Literal["tick", "plan"]


@dataclass(frozen=True)
class Backend:
    """One rig kind and its capabilities (see the module docstring); ``rig`` and ``check`` name
    the backend's class ``Class(config: RigConfig, dt_s: float)`` and its validation-time check
    ``check(config, dt_s, plan)`` (raising ``ConfigError``) as ``"module:attribute"``."""

    kind: str
    hybrid: bool
    parallel_safe: bool
    stepping: Stepping
    compiled: bool
    rig: str
    check: str | None = None
    networked: bool = False
    benchmark_plant: bool = False
    interlock: bool = False
    in_campaigns: bool = True

    def build(self, config: RigConfig, dt_s: float) -> Rig | PlanRig:
        """A rig of this kind for ``config``, ticking every ``dt_s``."""
        rig_class: Callable[[RigConfig, float], Any] = _load(self.rig)
        return rig_class(config, dt_s)

    def check_config(self, config: RigConfig, dt_s: float, plan: RunPlan) -> None:
        """``ConfigError`` for a configuration this backend cannot run, or a plan it cannot carry out."""
        if self.check is not None:
            _load(self.check)(config, dt_s, plan)


BACKENDS: dict[str, Backend] = {backend.kind: backend for backend in (
    Backend("simulated", hybrid=True, parallel_safe=True, stepping="tick", compiled=True,
            rig="rtahs.rig.simulated:SimulatedRig", check="rtahs.rig.checks:check_rig"),
    Backend("conventional", hybrid=False, parallel_safe=True, stepping="plan", compiled=False,
            rig="rtahs.rig.conventional:ConventionalRig", check="rtahs.rig.checks:check_conventional"),
    Backend("remote", hybrid=True, parallel_safe=False, stepping="tick", compiled=False,  # a rig served by rtahs rig-server
            rig="rtahs.rig.remote:RemoteRig", check="rtahs.rig.checks:check_rig", networked=True),  # it serves a simulated rig by default
    Backend("vrths", hybrid=True, parallel_safe=True, stepping="tick", compiled=True,  # the vRTHS benchmark's plant
            rig="rtahs.rig.vrths:VrthsRig", benchmark_plant=True, interlock=True),
    Backend("replay", hybrid=True, parallel_safe=True, stepping="tick", compiled=False,
            rig="rtahs.rig.replay:ReplayRig", in_campaigns=False),
)}

BACKEND_MODULES: frozenset[str] = frozenset(name.partition(":")[0] for backend in BACKENDS.values()
                                           for name in (backend.rig, backend.check) if name)  # the code of every backend
CAMPAIGN_KINDS: tuple[str, ...] = tuple(kind for kind, backend in BACKENDS.items() if backend.in_campaigns)
SERVABLE_KINDS: tuple[str, ...] = tuple(kind for kind, backend in BACKENDS.items()
                                        if backend.stepping == "tick" and backend.in_campaigns and not backend.networked
                                        and not backend.interlock)
DEFAULT_KIND = "simulated"


def backend(kind: str) -> Backend:
    """The backend of rig kind ``kind`` (``KeyError`` naming the known kinds for another)."""
    try:
        return BACKENDS[kind]
    except KeyError:
        raise KeyError(f"no rig backend {kind!r}; known: {', '.join(BACKENDS)}") from None


def servable(kind: str) -> Backend:
    """The backend ``rtahs rig-server`` serves for ``kind`` (``ValueError``, one line naming the
    servable kinds, for another; see the module docstring)."""
    if kind not in SERVABLE_KINDS:
        raise ValueError(f"{kind!r} cannot be served; rtahs rig-server serves a rig stepped tick by tick that a campaign may name "
                         f"and that is not itself networked nor has an interlock of its own: {', '.join(SERVABLE_KINDS)}")
    return BACKENDS[kind]


def is_hybrid(kind: str) -> bool:
    """Whether a rig of ``kind`` closes a controller loop around the model (see ``Backend.hybrid``)."""
    return backend(kind).hybrid


def build_rig(config: RigConfig, dt_s: float) -> Rig | PlanRig:
    """The rig backend of ``config.kind``, ticking every ``dt_s``."""
    return backend(config.kind).build(config, dt_s)


def check_rig_config(config: RigConfig, dt_s: float, plan: RunPlan) -> None:
    """``ConfigError`` for a rig configuration its backend cannot run, or a run plan it cannot
    carry out (validation time: no rig built)."""
    backend(config.kind).check_config(config, dt_s, plan)


def rig_limits(config: RigConfig, dt_s: float) -> RigLimits:
    """The limits a rig of ``config`` gives its controller (taken from the rig itself, so that a
    limit a backend adds, like the simulated rig's noisy channels, is kept)."""
    return build_rig(config, dt_s).limits


def _load(name: str) -> Any:
    module, _, attribute = name.partition(":")
    return getattr(import_module(module), attribute)
