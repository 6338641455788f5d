"""The parameter vector of a fit: which configuration keys, their bounds and fitting coordinates.

:class:`ParamSpec` is one fitted configuration key (start, bounds, fitting transform: ln of the
ratio to the start for a parameter of one sign, a scaled offset for one whose range spans 0);
:class:`Parameters` is the vector (values ↔ fitting coordinates ``u``, bounds in ``u``);
:func:`param_specs` builds it from a model, checking every key and bound; :func:`parse_bounds` and
:func:`parse_weights` read what a user types.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from .model import Model
from .residuals import DEFAULT_WEIGHTS, TARGETS

FloatArray = npt.NDArray[np.float64]

DEFAULT_PARAMETERS: tuple[str, ...] = (
    "vertical_cable.normal_drag",
    "vertical_cable.bending_stiffness",
    "vertical_cable.bending_damping",
    "towed_body.moment_rate",
    "towed_body.moment_slope",
    "wave_section.float_net_buoyancy",
    "wave_section.sinker_net_weight",
)
"""Parameters fitted when none are named: the cables' normal drag coefficient, bending stiffness and
damping, the towed body's pitch damping (m_z^ω̄z) and restoring (m_z^α) derivatives, and the items'
net buoyancy."""

PHYSICAL_BOUNDS: dict[str, tuple[float, float, str]] = {
    "vertical_cable.normal_drag": (0.3, 3.0, "cross-flow Cd of a cylinder, Re 1e2–1e5, stranded"),
    "vertical_cable.tangential_drag": (0.001, 0.1, "skin friction on π·d·l"),
    "vertical_cable.bending_stiffness": (1e-4, 50.0, "EI [N·m²] of 6 mm synthetic to wire rope"),
    "vertical_cable.bending_damping": (1e-6, 1.0, "hinge damping [N·m·s]"),
    "vertical_cable.added_mass": (0.5, 2.0, "normal added-mass coefficient of a cylinder"),
    "wave_section.normal_drag": (0.3, 3.0, "cross-flow Cd of a cylinder"),
    "wave_section.bending_stiffness": (1e-4, 50.0, "EI [N·m²]"),
    "wave_section.bending_damping": (1e-6, 1.0, "hinge damping [N·m·s]"),
    "wave_section.float_net_buoyancy": (0.2, 20.0, "net buoyancy of one float [N]"),
    "wave_section.sinker_net_weight": (0.2, 20.0, "net weight of one sinker [N] (≤ its weight)"),
    "wave_section.item_drag_area": (1e-5, 1e-2, "CdA of one item [m²]"),
    "lead_fish.wet_weight": (10.0, 1000.0, "lead fish weight in water [N]"),
    "lead_fish.drag_area": (1e-4, 0.5, "lead fish CdA [m²]"),
    "towed_body.moment_rate": (-1.0, -1e-4, "pitch damping m_z^ω̄z: negative (damping)"),
    "towed_body.moment_slope": (-1.0, -1e-4, "pitch restoring m_z^α: negative (stable)"),
    "towed_body.lift_slope": (0.01, 5.0, "lift slope C_y^α [1/rad]"),
    "towed_body.lift_rate": (-2.0, 2.0, "C_y^ω̄z"),
    "towed_body.normal_drag": (0.3, 3.0, "cross-flow Cd of the body"),
    "towed_body.net_buoyancy": (-20.0, 20.0, "buoyancy minus weight [N]"),
    "towed_body.x_cg": (-0.1, 0.1, "CG ahead of CB, fraction of length"),
    "towed_body.z_cg": (-0.05, 0.05, "CG below CB [m]"),
    "towed_body.added_mass": (0.5, 2.0, "transverse added-mass coefficient"),
}
"""Physical bounds ``(lo, hi, why)`` of fittable parameters (SI units as the configuration)."""


@dataclass(frozen=True)
class ParamSpec:
    """A fitted parameter: configuration key, start value, bounds, and the fitting transform.

    Attributes
    ----------
    name
        The configuration key.
    start
        Its starting value (the key's unit).
    lo, hi
        Its bounds (the key's unit).
    """

    name: str
    start: float
    lo: float
    hi: float

    @property
    def transform(self) -> str:
        """``"log"`` (positive bounds), ``"neglog"`` (negative bounds) or ``"lin"``."""
        if self.lo > 0:
            return "log"
        if self.hi < 0:
            return "neglog"
        return "lin"

    @property
    def scale(self) -> float:
        """The unit of a ``"lin"`` fitting coordinate (the key's unit)."""
        return max(abs(self.start), 0.1 * (self.hi - self.lo), 1e-12)

    def to_u(self, p: float) -> float:
        """Fitting coordinate of a value: ln(p/start) (log, neglog) or (p − start)/scale (lin).

        Parameters
        ----------
        p
            A value (the key's unit); 0 at the start.
        """
        if self.transform in ("log", "neglog"):
            return math.log(p / self.start)
        return (p - self.start) / self.scale

    def from_u(self, u: float) -> float:
        """The value (the key's unit) at fitting coordinate ``u``.

        Parameters
        ----------
        u
            Fitting coordinate (0 at the start).
        """
        if self.transform in ("log", "neglog"):
            return self.start * math.exp(u)
        return self.start + u * self.scale

    def u_bounds(self) -> tuple[float, float]:
        """The bounds in fitting coordinates, ``(low, high)``."""
        a, b = self.to_u(self.lo), self.to_u(self.hi)
        return (min(a, b), max(a, b))


@dataclass(frozen=True)
class Parameters:
    """The parameter vector of a fit: its specs, and values ↔ fitting coordinates ``u``.

    Attributes
    ----------
    specs
        One :class:`ParamSpec` per fitted key, in the order of ``u``.
    """

    specs: tuple[ParamSpec, ...]

    def __len__(self) -> int:
        return len(self.specs)

    @property
    def names(self) -> list[str]:
        """The configuration keys, in the order of ``u``."""
        return [s.name for s in self.specs]

    @property
    def start(self) -> dict[str, float]:
        """The starting values (each key's unit)."""
        return {s.name: s.start for s in self.specs}

    def values(self, u: FloatArray) -> dict[str, float]:
        """The values (each key's unit) at fitting coordinates ``u``.

        Parameters
        ----------
        u
            Fitting coordinates, one per spec.
        """
        return {s.name: s.from_u(float(x)) for s, x in zip(self.specs, u, strict=True)}

    def u_start(self) -> FloatArray:
        """The start in fitting coordinates (zeros, up to rounding)."""
        return np.array([s.to_u(s.start) for s in self.specs])

    def u_bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds in fitting coordinates."""
        return (np.array([s.u_bounds()[0] for s in self.specs]),
                np.array([s.u_bounds()[1] for s in self.specs]))

    def subset(self, idx: Sequence[int]) -> Parameters:
        """The parameters at positions ``idx``, in that order.

        Parameters
        ----------
        idx
            Positions in :attr:`specs`.
        """
        return Parameters(tuple(self.specs[i] for i in idx))

    def restarted(self, values: Mapping[str, float]) -> Parameters:
        """The same keys and bounds, starting from ``values``.

        Parameters
        ----------
        values
            Key → new start (each key's unit).
        """
        return Parameters(tuple(ParamSpec(s.name, values[s.name], s.lo, s.hi) for s in self.specs))


def parse_bounds(items: Sequence[str] | Mapping[str, tuple[float, float]] | None
                 ) -> dict[str, tuple[float, float]]:
    """Bounds of fitted parameters: ``["a.b=lo:hi", ...]`` (or a mapping) → {key: (lo, hi)}.

    Parameters
    ----------
    items
        ``KEY=LO:HI`` texts, or key → ``(lo, hi)`` (the key's unit).

    Raises
    ------
    ConfigError
        A text that is not ``KEY=LO:HI``.
    """
    if items is None:
        return {}
    if isinstance(items, Mapping):
        return {k: (float(v[0]), float(v[1])) for k, v in items.items()}
    out: dict[str, tuple[float, float]] = {}
    for s in items:
        k, sep, r = s.partition("=")
        lo, sep2, hi = r.partition(":")
        try:
            if not (sep and sep2):
                raise ValueError
            out[k.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ConfigError(f"`bounds` {s!r}: expected KEY=LO:HI "
                              "(e.g. vertical_cable.normal_drag=0.5:2)") from None
    return out


def parse_weights(items: Sequence[str] | Mapping[str, float] | str | None) -> dict[str, float]:
    """The full weight table (:data:`~trialkit.simulator.calibrate.residuals.TARGETS`).

    Parameters
    ----------
    items
        ``"pitch_psd=1,pitch_mean=2"`` (or a list of such, or target → weight [–]); targets not
        named keep their default weight 1.

    Raises
    ------
    ConfigError
        An unknown target, a negative or non-finite weight, every weight 0.
    """
    w = dict(DEFAULT_WEIGHTS)
    if items is None:
        return w
    pairs: list[tuple[str, float]]
    if isinstance(items, Mapping):
        pairs = list(items.items())
    else:
        texts = [items] if isinstance(items, str) else list(items)
        pairs = []
        for t in texts:
            for part in t.split(","):
                if not part.strip():
                    continue
                k, sep, v = part.partition("=")
                try:
                    if not sep:
                        raise ValueError
                    pairs.append((k.strip(), float(v)))
                except ValueError:
                    raise ConfigError(f"`weights` {part!r}: expected TARGET=WEIGHT "
                                      f"(targets: {', '.join(TARGETS)})") from None
    for target, weight in pairs:
        if target not in TARGETS:
            raise ConfigError(f"weight {target!r}: unknown target (targets: {', '.join(TARGETS)})")
        if weight < 0 or not math.isfinite(weight):
            raise ConfigError(f"weight {target} = {weight}: expected a number ≥ 0")
        w[target] = float(weight)
    if not any(w.values()):
        raise ConfigError("weights: at least one target needs a weight > 0")
    return w


def param_specs(model: Model, names: Sequence[str],
                bounds: Mapping[str, tuple[float, float]]) -> Parameters:
    """The parameter vector: start values from the model, bounds given or physical.

    Parameters
    ----------
    model
        The calibration model (its current values are the start).
    names
        The configuration keys to fit.
    bounds
        Key → ``(lo, hi)`` (the key's unit), overriding :data:`PHYSICAL_BOUNDS` (which a model's
        ``limit`` may narrow by the configuration's cross-key rules).

    Raises
    ------
    ConfigError
        A key named twice, bounds of a key not fitted, no bounds known, LO ≥ HI, or bounds that
        exclude the start.
    """
    if len(set(names)) != len(names):
        raise ConfigError(f"`params`: a parameter is named twice ({', '.join(names)})")
    unknown = [k for k in bounds if k not in names]
    if unknown:
        raise ConfigError(f"`bounds` {unknown[0]}: not among the fitted parameters "
                          f"({', '.join(names)})")
    specs = []
    for n in names:
        p0 = model.value(n)
        if n in bounds:
            lo, hi = bounds[n]
        elif n in PHYSICAL_BOUNDS:
            lo, hi, _ = PHYSICAL_BOUNDS[n]
            cap = getattr(model, "limit", None)
            if cap is not None:
                lo, hi = cap(n, lo, hi)
        else:
            raise ConfigError(f"{n}: no physical bounds known for this parameter; give them with "
                              f"`bounds` {n}=LO:HI")
        if not hi > lo:
            raise ConfigError(f"bounds of {n}: expected LO < HI, got {lo:g}:{hi:g}")
        rng = getattr(model, "key_range", None)
        if rng is not None and n in bounds:
            klo, khi, lo_open, unit = rng(n)
            below = klo is not None and (lo < klo or (lo_open and lo <= klo))
            above = khi is not None and hi > khi
            if below or above:
                u = "" if unit in ("", "-") else f" {unit}"
                a = "−∞" if klo is None else f"{klo:g}"
                b = "∞" if khi is None else f"{khi:g}"
                raise ConfigError(f"`bounds` of {n} [{lo:g}, {hi:g}] lie outside the key's range "
                                  f"{'(' if lo_open else '['}{a}, {b}]{u}; give bounds inside it")
        if not lo <= p0 <= hi:
            raise ConfigError(f"bounds of {n} [{lo:g}, {hi:g}] exclude its starting value {p0:g}; "
                              f"widen `bounds` or start from a value inside (`config`)")
        specs.append(ParamSpec(n, p0, lo, hi))
    return Parameters(tuple(specs))


__all__ = [
    "DEFAULT_PARAMETERS",
    "PHYSICAL_BOUNDS",
    "ParamSpec",
    "Parameters",
    "param_specs",
    "parse_bounds",
    "parse_weights",
]
