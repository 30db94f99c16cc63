"""The axis parameters of one decoupled degree of freedom (SPEC §1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import _core
from ._validate import real
from .errors import InvalidParameterError


@dataclass(frozen=True)
class Axis:
    """One axis ``x1' = x2``, ``x2' = -b x2 + u + d`` under the cruise-speed controller
    ``u = -alpha * sign(beta * sgn(x1 - xd) + x2)``.

    All values are per unit inertia (axis units): divide physical torques by the inertia,
    or use :meth:`Axis.from_physical`.

    Parameters
    ----------
    b : float
        Viscous friction coefficient, 1/s. Must be > 0.
    alpha : float
        Control authority (acceleration), rad/s² (or m/s²). Must satisfy
        ``alpha > b*beta + |d|`` (Theorem 5: both sliding lines exist).
    beta : float
        Cruise speed magnitude, rad/s (or m/s). Must be > 0.
    d : float, default 0.0
        Constant matched disturbance (acceleration), rad/s² (or m/s²).

    ``b``, ``alpha`` and ``beta`` must also be normal doubles (at least
    ``sys.float_info.min``, 2.2250738585072014e-308: a subnormal has lost digits), and the
    terminal velocities ``(d -+ alpha)/b`` of the closed forms finite
    (``(alpha + |d|)/b <= sys.float_info.max``); SPEC §1, *Representable parameters*.

    Raises
    ------
    TypeError
        A parameter is not a real number.
    InvalidParameterError
        (a ``ValueError``) A parameter is not finite, or breaks one of the rules above; its
        ``name`` and ``rule`` say which and why.

    An axis pickles as its four parameters and is loaded through this constructor, so a
    loaded axis obeys the same rules.

    Examples
    --------
    >>> Axis(2.0, 5.0, 1.0)
    Axis(b=2.0, alpha=5.0, beta=1.0, d=0.0)
    """

    b: float
    alpha: float
    beta: float
    d: float = 0.0

    def __post_init__(self) -> None:
        for name in ("b", "alpha", "beta", "d"):
            object.__setattr__(self, name, real(name, getattr(self, name), InvalidParameterError))
        _core.check_axis(self.b, self.alpha, self.beta, self.d)
        object.__setattr__(self, "_params", (self.b, self.alpha, self.beta, self.d))

    def __reduce__(self) -> tuple[Any, tuple[float, float, float, float]]:
        # Loaded through the constructor (and its checks), never by restoring its fields.
        return (type(self), self.params)

    @classmethod
    def from_physical(
        cls,
        inertia: Any,
        damping: Any,
        torque: Any,
        cruise_speed: Any,
        disturbance: Any = 0.0,
    ) -> Axis:
        """Axis of ``J x'' = -b^ x' + tau + tau_d`` with ``|tau| = torque``.

        Parameters
        ----------
        inertia : float
            Moment of inertia ``J``, kg m² (or mass, kg). Must be > 0.
        damping : float
            Viscous friction ``b^``, N m s/rad (or N s/m). Must be > 0.
        torque : float
            Control torque magnitude ``alpha``, N m (or N).
        cruise_speed : float
            ``beta``, rad/s (or m/s).
        disturbance : float, default 0.0
            Constant disturbance torque, N m (or N).

        Returns
        -------
        Axis
            ``Axis(damping/J, torque/J, cruise_speed, disturbance/J)``.

        Raises
        ------
        TypeError, ValueError
            As for :class:`Axis`, naming ``inertia`` or ``damping`` when those are wrong.
        """
        args = {
            "inertia": inertia,
            "damping": damping,
            "torque": torque,
            "cruise_speed": cruise_speed,
            "disturbance": disturbance,
        }
        vals = [real(k, v, InvalidParameterError) for k, v in args.items()]
        b, alpha, beta, d = _core.axis_from_physical(*vals)
        return cls(b, alpha, beta, d)

    @classmethod
    def from_plant(
        cls,
        sys: Any,
        torque: Any,
        cruise_speed: Any,
        disturbance: Any = 0.0,
    ) -> Axis:
        """Axis of a python-control plant ``K/(s (J s + b^))`` or ``K/(s (tau s + 1))``
        (from position to the plant's input) driven by ``|input| = torque``.

        The plant gives ``b = b^/J`` (``1/tau``) and the input gain ``k = K/J`` (``K/tau``):
        the axis is ``Axis(b, k*torque, cruise_speed, k*disturbance)``. With ``K = 1`` and the
        input a torque in N m, this is :meth:`from_physical` ``(J, b^, torque, ...)``.

        Parameters
        ----------
        sys : control.TransferFunction or control.StateSpace
            Continuous-time, single-input single-output, of the form above (a ``StateSpace`` is
            converted with ``control.tf``; round-off below 1e-10 of the largest coefficient
            counts as zero). Needs the extra ``control`` (``pip install 'cruise_smc[control]'``).
        torque : float
            Magnitude of the relay's input, in the plant's input unit (e.g. N m).
        cruise_speed : float
            ``beta``, rad/s (or m/s).
        disturbance : float, default 0.0
            Constant disturbance at the plant's input, in the input unit.

        Returns
        -------
        Axis

        Raises
        ------
        ImportError
            python-control is not installed.
        TypeError
            ``sys`` is neither a ``TransferFunction`` nor a ``StateSpace``; an argument is not a
            real number.
        ValueError
            ``sys`` is not SISO, not continuous-time, or not of the form above (the message
            gives the expected form and the transfer function found); the axis breaks a rule
            of :class:`Axis` (named).

        Examples
        --------
        >>> import control
        >>> Axis.from_plant(control.tf([1], [0.5, 1, 0]), torque=3.0, cruise_speed=1.0)
        Axis(b=2.0, alpha=6.0, beta=1.0, d=0.0)
        """
        from ._control import plant_gains

        b, k = plant_gains(sys)
        vals = {
            "torque": real("torque", torque, InvalidParameterError),
            "cruise_speed": real("cruise_speed", cruise_speed, InvalidParameterError),
            "disturbance": real("disturbance", disturbance, InvalidParameterError),
        }
        return cls(b, k * vals["torque"], vals["cruise_speed"], k * vals["disturbance"])

    @property
    def params(self) -> tuple[float, float, float, float]:
        """``(b, alpha, beta, d)``."""
        params: tuple[float, float, float, float] = self.__dict__["_params"]
        return params

    def time_to_speed(self, x2: Any, v_star: Any) -> float:
        """Closed-form time (s) for the velocity to go from ``x2`` to ``v_star`` (rad/s or
        m/s) under the constant control that drives it there (SPEC §3).

        The control is ``u = -alpha`` (``s = +1``) when ``x2 > v_star``, ``u = +alpha``
        otherwise, so the time is ``ln((x2 - c)/(v_star - c))/b`` with the terminal velocity
        ``c = (d - alpha s)/b``. With ``v_star = -beta`` from ``x2 < -beta`` (or ``+beta``
        from ``x2 > beta``) it is the time to reach the sliding line, the paper's Remark 2
        (whose printed formula for ``x2 < -beta`` has a wrong denominator). Computed by the
        core (``Axis::time_to_speed``).

        Returns
        -------
        float
            ``0`` when ``x2 == v_star``; NaN or ``inf`` when ``v_star`` is not between ``x2``
            and ``c`` (the velocity never gets there).

        Raises
        ------
        TypeError
            ``x2`` or ``v_star`` is not a real number.
        ValueError
            ``x2`` or ``v_star`` is not finite.

        Examples
        --------
        >>> round(Axis(2.0, 5.0, 1.0).time_to_speed(3.0, 1.0), 6)
        0.225993
        """
        return _core.time_to_speed(self.params, real("x2", x2), real("v_star", v_star))
