"""Mismatched nominal models: the exact equivalent axes of the Cartesian robot and the
Theorem 5 check on them (warning or refusal)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validate import real_array
from ..axis import Axis
from ..errors import InvalidParameterError, Theorem5Warning
from ..reference import Reference
from . import EXAMPLE8_ALPHA, EXAMPLE8_B, EXAMPLE8_BETA
from .models import CartesianRobot, Disturbance, Model

if TYPE_CHECKING:
    pass


def _example8_axes() -> list[Axis]:
    return [
        Axis(b, a, s) for b, a, s in zip(EXAMPLE8_B, EXAMPLE8_ALPHA, EXAMPLE8_BETA, strict=True)
    ]


@dataclass(frozen=True)
class EquivalentAxis:
    """The exact one-axis equivalent of a coordinate of the Cartesian robot under a decoupling
    law computed from a mismatched nominal model (:func:`equivalent_axes`; the numbers are the
    core's). Its numbers need not satisfy Theorem 5, so it is not an :class:`~cruise_smc.Axis`;
    :meth:`axis` validates it into one.

    Attributes
    ----------
    b : float
        ``b_i / rho_i``, 1/s.
    alpha : float
        ``alpha_i / rho_i``, m/s².
    beta : float
        ``beta_i`` (unchanged: ``sigma`` does not involve the model), m/s.
    d : float
        ``(gh_i - g_i + f_i) / mu_i``, m/s²: the gravity force the model compensates minus the
        true one, plus the constant external force, per unit of true effective mass.
    rho : float
        ``mu_i / mu^_i``, true over nominal effective mass (dimensionless).
    margin : float
        Theorem 5 margin ``alpha - b beta - |d|``, m/s² (``> 0``: the sliding lines exist).
    """

    b: float
    alpha: float
    beta: float
    d: float
    rho: float
    margin: float

    def axis(self) -> Axis:
        """The equivalent axis as a :class:`cruise_smc.Axis` (``b`` in 1/s, ``alpha`` and ``d``
        in m/s², ``beta`` in m/s), for the exact engine.

        Raises
        ------
        ValueError
            Outside Theorem 5 (``alpha <= b*beta + |d|``).
        """
        return Axis(self.b, self.alpha, self.beta, self.d)


def _mismatch_args(
    truth: Any, nominal: Any, axes: Sequence[Axis] | None, force: npt.ArrayLike | None
) -> tuple[Any, ...]:
    for name, model in (("truth", truth), ("nominal", nominal)):
        if not isinstance(model, CartesianRobot):
            raise TypeError(f"{name} must be a CartesianRobot, got {type(model).__name__}")
    laws = _example8_axes() if axes is None else list(axes)
    for i, ax in enumerate(laws):
        if not isinstance(ax, Axis):
            raise TypeError(f"axes[{i}] must be a cruise_smc.Axis, got {type(ax).__name__}")
    f = np.zeros(3) if force is None else real_array("force", force, (3,))
    return (
        truth._model,
        nominal._model,
        [(a.b, a.alpha, a.beta, a.d) for a in laws],
        [float(v) for v in f],
    )


def equivalent_axes(
    truth: CartesianRobot,
    nominal: CartesianRobot,
    axes: Sequence[Axis] | None = None,
    *,
    force: npt.ArrayLike | None = None,
) -> tuple[EquivalentAxis, EquivalentAxis, EquivalentAxis]:
    """The exact axis each coordinate of the Cartesian robot ``truth`` follows under the
    decoupling law computed from ``nominal`` (the core's mapping, theory page "Model mismatch").

    With ``mu`` the effective masses (kg), ``rho_i = mu_i / mu^_i`` and ``u_i = -alpha_i s_i``
    (a constant target), coordinate ``i`` is exactly the axis ``(b_i/rho_i, alpha_i/rho_i,
    beta_i, d_i)`` with ``d_i = (gh_i - g_i + f_i)/mu_i``, ``g = (0, 0, m3 g)`` the true and
    ``gh = (0, 0, m3^ g^)`` the compensated gravity force (N), ``f`` the constant external force
    (N). The mapping is exact for regulation only (with a tracking reference the feedforward is
    scaled by ``1/rho`` too).

    Parameters
    ----------
    truth, nominal : CartesianRobot
        The true robot and the model the controller uses.
    axes : sequence of 3 Axis, optional
        The laws ``(b, alpha, beta)`` (``d = 0``); default Example 8's.
    force : array_like, shape (3,), optional
        Constant external force on the true robot, N; default 0.

    Returns
    -------
    tuple of 3 EquivalentAxis
        x, y, z.

    Raises
    ------
    TypeError
        A model is not a CartesianRobot, an axis not an Axis, ``force`` not real.
    ValueError
        A mass or ``g`` breaks its rule, not 3 axes, an axis with ``d != 0``, ``force`` not
        finite or of another shape.
    """
    rows = _core.robot_equivalent_axes(*_mismatch_args(truth, nominal, axes, force))
    x, y, z = (
        EquivalentAxis(b=r.b, alpha=r.alpha, beta=r.beta, d=r.d, rho=r.rho, margin=r.margin)
        for r in rows
    )
    return x, y, z


def theorem5_violations(
    truth: CartesianRobot,
    nominal: CartesianRobot,
    axes: Sequence[Axis] | None = None,
    *,
    force: npt.ArrayLike | None = None,
) -> list[tuple[int, str]]:
    """The coordinates whose equivalent axis (:func:`equivalent_axes`, same arguments) violates
    Theorem 5, as ``(axis index, message)`` pairs; empty when every one keeps it.

    The rule (the core's): ``alpha_i/rho_i > (b_i/rho_i) beta_i + |d_i|``, equivalently
    ``alpha_i - b_i beta_i > rho_i |d_i| = |gh_i - g_i + f_i| / mu^_i`` in the law's own
    parameters (m/s²). A mass error alone never breaks it (it scales ``b`` and ``alpha`` by
    the same ``1/rho``); the uncompensated force per unit of *nominal* effective mass must stay
    below the law's margin ``alpha - b beta``. Without external force only z can fail, iff
    ``alpha_3 - b_3 beta_3 <= |g^ - g m3/m3^|``. The message names the axis and the numbers.

    Raises
    ------
    TypeError, ValueError
        With the errors as :func:`equivalent_axes`.
    """
    return [
        (int(i), str(m))
        for i, m in _core.robot_theorem5_violations(*_mismatch_args(truth, nominal, axes, force))
    ]


def _check_theorem5(
    plant: Model,
    nominal: Model,
    axes: tuple[Axis, ...],
    targets: tuple[float | Reference, ...],
    disturbance: Disturbance | None,
    strict: bool,
    stacklevel: int,
) -> None:
    """Warns (``Theorem5Warning``) or, with ``strict``, raises
    :class:`~cruise_smc.InvalidParameterError` (naming ``nominal``) for every axis a
    mismatched Cartesian nominal model maps outside Theorem 5 (the core's rule), in the cases
    where the mapping is exact: both models Cartesian, 3 constant targets, no disturbance or a
    constant one. Anything else is left to :func:`simulate`'s own checks."""
    if not (isinstance(plant, CartesianRobot) and isinstance(nominal, CartesianRobot)):
        return
    if len(axes) != 3 or len(targets) != 3 or any(isinstance(t, Reference) for t in targets):
        return
    force = None
    if disturbance is not None:
        profiles = disturbance._profiles
        values = [] if profiles is None else [p.constant_value for p in profiles]
        if len(values) != 3 or any(v is None for v in values):
            return
        force = [float(v) for v in values if v is not None]
    bad = theorem5_violations(plant, nominal, axes, force=force)
    if bad and strict:
        raise InvalidParameterError(
            "nominal", "refused (strict=True): " + "; ".join(m for _, m in bad)
        )
    for _, message in bad:
        warnings.warn(
            Theorem5Warning(f"{message} (pass strict=True to refuse such a run)"),
            stacklevel=stacklevel,
        )
