"""The mechanisms and disturbances of a robot run: the paper's Cartesian robot, a two-link
arm, the torsional plant, any model given by Python functions, and the :class:`Disturbance`
added to the torques."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validate import count, real, real_array
from ..errors import InvalidInputError
from . import _EX8, FloatArray


def _reduce(model: Any) -> tuple[Any, tuple[Any, ...]]:
    """The pickle of a model: its class and its constructor arguments (the core's model is
    rebuilt, and validated, on load)."""
    args = tuple(getattr(model, f.name) for f in dataclasses.fields(model) if f.init)
    return (type(model), args)


@dataclass(frozen=True)
class CartesianRobot:
    """The 3-DOF Cartesian robot of the paper's eq. (31), z vertical.

    ``M = diag(m1 + m2 + m3, m2 + m3, m3)``, ``C = 0``, ``g(q) = (0, 0, m3 g)``.

    Parameters
    ----------
    m1, m2, m3 : float
        Point masses, kg (> 0). Defaults: Example 8 (SPEC §5).
    g : float
        Gravitational acceleration, m/s² (>= 0).

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (checked when the robot is built, by the
        core, with the parameter's name).
    """

    m1: float = _EX8.robot.m1
    m2: float = _EX8.robot.m2
    m3: float = _EX8.robot.m3
    g: float = _EX8.robot.g
    _model: _core.CartesianRobotModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "m3", "g"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        model = _core.CartesianRobotModel(m1=self.m1, m2=self.m2, m3=self.m3, g=self.g)
        object.__setattr__(self, "_model", model)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return _reduce(self)

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (3)."""
        return 3

    @property
    def effective_masses(self) -> FloatArray:
        """``(m1 + m2 + m3, m2 + m3, m3)``, kg, shape (3,) (from the core)."""
        return np.array(self._model.effective_masses)

    @property
    def weight(self) -> float:
        """The gravity force on axis 3, ``m3 g``, N (from the core)."""
        return self._model.weight


@dataclass(frozen=True)
class TwoLinkArm:
    """A planar two-link arm with a coupling scale ``epsilon`` (``0``: two decoupled joints).

    ``M = [[a + 2 eps h cos q2, eps (d + h cos q2)], [eps (d + h cos q2), d]]`` with
    ``a = i1 + i2 + m1 lc1² + m2 (l1² + lc2²)``, ``d = i2 + m2 lc2²``, ``h = m2 l1 lc2``;
    ``C`` is the Christoffel form of this ``M``; gravity ``g0`` acts in the arm's plane
    (``g0 = 0``: horizontal plane).

    Parameters
    ----------
    m1, m2 : float
        Link masses, kg (> 0).
    l1 : float
        Length of link 1, m (> 0).
    lc1, lc2 : float
        Distance of each link's centre of mass from its joint, m (> 0).
    i1, i2 : float
        Link inertias about their centres, kg m² (>= 0).
    g0 : float
        Gravity in the plane, m/s² (>= 0).
    epsilon : float
        Coupling scale (>= 0); 1 is the textbook arm.

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (checked when the arm is built, by the core,
        with the parameter's name).
    """

    m1: float = 1.0
    m2: float = 1.0
    l1: float = 1.0
    lc1: float = 0.5
    lc2: float = 0.5
    i1: float = 0.083
    i2: float = 0.083
    g0: float = 0.0
    epsilon: float = 1.0
    _model: _core.TwoLinkArmModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "lc1", "lc2", "i1", "i2", "g0", "epsilon"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        model = _core.TwoLinkArmModel(
            m1=self.m1,
            m2=self.m2,
            l1=self.l1,
            lc1=self.lc1,
            lc2=self.lc2,
            i1=self.i1,
            i2=self.i2,
            g0=self.g0,
            epsilon=self.epsilon,
        )
        object.__setattr__(self, "_model", model)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return _reduce(self)

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (2)."""
        return 2

    def decoupled(self) -> TwoLinkArm:
        """The same arm with ``epsilon = 0``, a natural nominal model."""
        return dataclasses.replace(self, epsilon=0.0)


@dataclass(frozen=True)
class TorsionalPlant:
    """The torsional plant of Example 9: ``J q'' + b^ q' = tau`` (1 DOF).

    Parameters
    ----------
    inertia : float
        ``J``, kg m² (> 0). Default 0.0206.
    damping : float
        Physical viscous friction ``b^``, N m s/rad (>= 0). Default 0.05. The decoupling law
        cancels the *nominal* friction, so with a perfect nominal model ``tau = J u`` and the
        axis friction is ``b`` of the axis law (Example 9: ``b = b^/J``).

    Raises
    ------
    TypeError
        A value is not a real number.
    ValueError
        A value is not finite, or breaks its rule (checked when the plant is built, by the
        core, with the parameter's name).
    """

    inertia: float = 0.0206
    damping: float = 0.05
    _model: _core.TorsionalModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("inertia", "damping"):
            object.__setattr__(self, name, real(name, getattr(self, name)))
        model = _core.TorsionalModel(inertia=self.inertia, damping=self.damping)
        object.__setattr__(self, "_model", model)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return _reduce(self)

    @property
    def dof(self) -> int:
        """Number of degrees of freedom (1)."""
        return 1


ArrayFunction = Callable[..., npt.ArrayLike]


@dataclass(frozen=True)
class PythonModel:
    """A model from Python callables (the slower path: each call crosses into Python).

    Parameters
    ----------
    inertia : callable
        ``inertia(q) -> (n, n)`` array, ``M(q)`` in kg or kg m² (consistent with the coordinates);
        must be symmetric positive definite.
    coriolis : callable
        ``coriolis(q, dq) -> (n, n)`` array, ``C(q, q')`` (``C q'`` in N or N m).
    gravity : callable
        ``gravity(q) -> (n,)`` array, ``g(q)``, generalized forces in N or N m.
    dof : int
        ``n`` (>= 1). ``q`` and ``dq`` are passed as float64 arrays of shape (n,).

    Raises
    ------
    TypeError
        A callable is not callable or ``dof`` is not an integer.
    ValueError
        ``dof < 1`` (from the core); at run time, a callable that raises or returns the wrong
        shape, or a non-SPD inertia (from :func:`simulate`).
    """

    inertia: ArrayFunction
    coriolis: ArrayFunction
    gravity: ArrayFunction
    dof: int
    _model: _core.CallableModel = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("inertia", "coriolis", "gravity"):
            if not callable(getattr(self, name)):
                raise TypeError(f"PythonModel.{name} must be callable")
        object.__setattr__(self, "dof", count("dof", self.dof))
        model = _core.CallableModel(
            inertia=_matrix(self.inertia),
            coriolis=_matrix(self.coriolis),
            gravity=_vector(self.gravity),
            dof=self.dof,
        )
        object.__setattr__(self, "_model", model)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return _reduce(self)


def _matrix(fn: ArrayFunction) -> Callable[..., FloatArray]:
    """``fn`` returning a C-contiguous float64 array (what the core reads)."""
    return lambda *a: np.ascontiguousarray(fn(*a), dtype=np.float64)


def _vector(fn: ArrayFunction) -> Callable[..., FloatArray]:
    """``fn`` returning a flat C-contiguous float64 array (what the core reads)."""
    return lambda *a: np.ascontiguousarray(np.asarray(fn(*a), dtype=np.float64).reshape(-1))


Model = CartesianRobot | TwoLinkArm | TorsionalPlant | PythonModel


@dataclass(frozen=True)
class Disturbance:
    """An external generalized force ``d(t)`` on the true plant (N or N m per coordinate).

    Build it with :meth:`constant`, :meth:`step`, :meth:`sinusoid` or :meth:`callable`; its
    length must be the plant's number of degrees of freedom (checked by :func:`simulate`, a
    ``ValueError`` naming ``disturbance``).
    """

    _profiles: tuple[_core.Profile, ...] | None = None
    _fn: Callable[[float], npt.ArrayLike] | None = None
    _jumps: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        profiles, fn, jumps = self._profiles, self._fn, self._jumps
        if (profiles is None) == (fn is None):
            raise InvalidInputError(
                "disturbance", "use Disturbance.constant/step/sinusoid/callable"
            )
        if profiles is not None and not (
            type(profiles) is tuple and all(isinstance(p, _core.Profile) for p in profiles)
        ):
            raise TypeError("Disturbance profiles must be a tuple of core profiles")
        if fn is not None and not callable(fn):
            raise TypeError("fn must be callable")
        if type(jumps) is not tuple or not all(type(t) is float for t in jumps):
            raise TypeError("jumps must be a tuple of floats")
        if profiles is not None and jumps:
            raise InvalidInputError("jumps", "are the jump times of a callable disturbance")

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # Loaded through the constructor and its checks.
        return (type(self), (self._profiles, self._fn, self._jumps))

    @classmethod
    def constant(cls, values: Sequence[float]) -> Disturbance:
        """``d(t) = values``, one per coordinate (N or N m), shape (n,).

        Raises
        ------
        TypeError
            ``values`` is not an array of real numbers.
        ValueError
            ``values`` is not one-dimensional or not finite.
        """
        v = real_array("values", values, (None,))
        return cls(tuple(_core.Profile.constant(float(x)) for x in v))

    @classmethod
    def step(cls, time: float, before: Sequence[float], after: Sequence[float]) -> Disturbance:
        """``d(t) = before`` for ``t < time``, ``after`` from ``time`` on.

        ``time`` in s; ``before`` and ``after`` in N or N m, shape (n,) each. The integrator ends
        a step exactly at ``time``.

        Raises
        ------
        TypeError
            A value is not a real number (or array of real numbers).
        ValueError
            Not finite, or ``after`` does not have the shape of ``before``.
        """
        tt = real("time", time)
        b = real_array("before", before, (None,))
        a = real_array("after", after, (len(b),))
        return cls(
            tuple(_core.Profile.step(tt, float(x), float(y)) for x, y in zip(b, a, strict=True))
        )

    @classmethod
    def sinusoid(
        cls,
        amplitude: Sequence[float],
        omega: float,
        phase: float = 0.0,
        offset: Sequence[float] | None = None,
    ) -> Disturbance:
        """``d(t) = offset + amplitude sin(omega t + phase)``.

        ``amplitude`` and ``offset`` (default 0) in N or N m, shape (n,); ``omega`` in rad/s;
        ``phase`` in rad.

        Raises
        ------
        TypeError
            A value is not a real number (or array of real numbers).
        ValueError
            Not finite, or ``offset`` does not have the shape of ``amplitude``.
        """
        amp = real_array("amplitude", amplitude, (None,))
        w = real("omega", omega)
        ph = real("phase", phase)
        off = np.zeros_like(amp) if offset is None else real_array("offset", offset, amp.shape)
        return cls(
            tuple(
                _core.Profile.sinusoid(float(a), w, ph, float(o))
                for a, o in zip(amp, off, strict=True)
            )
        )

    @classmethod
    def callable(
        cls, fn: Callable[[float], npt.ArrayLike], jumps: Sequence[float] = ()
    ) -> Disturbance:
        """``d(t) = fn(t)``, ``t`` in s, returning an array of shape (n,) in N or N m.

        The slower path (each evaluation calls Python). ``jumps`` lists the times (s) where
        ``fn`` is discontinuous: the integrator ends a step exactly at each.

        Raises
        ------
        TypeError
            ``fn`` is not callable, or ``jumps`` is not an array of real numbers.
        ValueError
            ``jumps`` is not one-dimensional or not finite; at run time (from :func:`simulate`),
            ``fn`` raising or returning the wrong shape or non-finite values.
        """
        if not callable(fn):
            raise TypeError("fn must be callable")
        j = real_array("jumps", jumps, (None,))
        return cls(None, fn, tuple(float(x) for x in j))

    def _spec(self) -> Any:
        if self._profiles is not None:
            return list(self._profiles)
        fn = self._fn
        assert fn is not None  # __post_init__: profiles or a callable
        return (
            lambda t: np.ascontiguousarray(np.asarray(fn(t), dtype=np.float64).reshape(-1)),
            list(self._jumps),
        )
