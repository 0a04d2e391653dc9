"""The problem file's schema (pydantic v2): structure, types and values.

Names and expressions are checked afterwards, in :mod:`riskplan.spec.problem`, where the
symbol table is known. ``schemas/problem.schema.json`` is exported from these models.
"""

from __future__ import annotations

import keyword
import math
import re
from typing import TYPE_CHECKING, Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    WithJsonSchema,
    model_validator,
)

from riskplan.bounds import BOUNDS
from riskplan.spec.expressions import RESERVED, ExpressionError, parse_number


def _number(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError("expected a number, got a boolean")
    if isinstance(value, str) and value.strip().endswith("%"):
        try:
            share = float(value.strip()[:-1]) / 100
        except ValueError:
            share = None
        raise ValueError(f"'{value}': write a probability as a number" + (f" ({share:g})" if share is not None else ""))
    if isinstance(value, str):
        try:
            return parse_number(value)
        except ExpressionError as exc:
            raise ValueError(f"expected a number or a constant expression such as pi/3 - 0.1: {exc}") from None
    if isinstance(value, (int, float)) and not math.isfinite(float(value)):
        raise ValueError("expected a finite number")
    return value


Number = Annotated[
    float,
    BeforeValidator(_number),
    WithJsonSchema({
        "anyOf": [
            {"type": "number"},
            {"type": "string", "description": "constant expression of numbers and pi, e.g. pi/3 - 0.1"},
        ]
    }),
]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _identifier(value: Any) -> Any:
    if not isinstance(value, str):
        raise ValueError(f"a name must be a string, got {type(value).__name__}")
    if not _IDENT.match(value):
        raise ValueError(f"'{value}' is not a valid name: use letters, digits and _, not starting with a digit")
    if value in RESERVED:
        raise ValueError(f"'{value}' is reserved ({', '.join(RESERVED)}): choose another name")
    if keyword.iskeyword(value):
        raise ValueError(f"'{value}' is a Python keyword: choose another name")
    return value


Identifier = Annotated[str, BeforeValidator(_identifier)]


def _expression_text(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError("expected an expression, got a boolean")
    if isinstance(value, (int, float)):
        return repr(value)
    return value


Expr = Annotated[
    str,
    BeforeValidator(_expression_text),
    WithJsonSchema({
        "anyOf": [{"type": "string", "description": "expression (see README: expressions)"}, {"type": "number"}]
    }),
]

Risk = Annotated[float, BeforeValidator(_number),
                 Field(gt=0.0, lt=1.0, description="acceptable probability, in (0, 1)")]
if TYPE_CHECKING:  # the registries' names are known only at run time
    BoundName = str
else:
    BoundName = Literal[BOUNDS]  # the bound registry's names


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _ordered(kind: str, low: float | None, high: float | None, strict: bool = True) -> None:
    if low is None or high is None:
        return
    if not (low < high if strict else low <= high):
        raise ValueError(f"{kind} needs low {'<' if strict else '<='} high (got low={low:g}, high={high:g})")


# --- distributions -----------------------------------------------------------------------


#: the distribution registry: file name -> spec class; the schema's union, the list of
#: supported names and the did-you-mean vocabulary are all generated from it
DISTRIBUTIONS: dict[str, type[_Strict]] = {}


def _registered(cls):
    DISTRIBUTIONS[cls.model_fields["dist"].annotation.__args__[0]] = cls
    return cls


@_registered
class UniformSpec(_Strict):
    dist: Literal["uniform"]
    low: Number
    high: Number

    @model_validator(mode="after")
    def _order(self):
        _ordered("uniform", self.low, self.high)
        return self

    def build(self):
        from riskplan.distributions import Uniform

        return Uniform(self.low, self.high)


@_registered
class NormalSpec(_Strict):
    dist: Literal["normal"]
    mean: Number = 0.0
    std: Annotated[Number, Field(gt=0, description="standard deviation (not variance)")]

    def build(self):
        from riskplan.distributions import Normal

        return Normal(self.mean, self.std)


@_registered
class BetaSpec(_Strict):
    dist: Literal["beta"]
    a: Annotated[Number, Field(gt=0)]
    b: Annotated[Number, Field(gt=0)]
    low: Number = 0.0
    high: Number = 1.0

    @model_validator(mode="after")
    def _order(self):
        _ordered("beta", self.low, self.high)
        return self

    def build(self):
        from riskplan.distributions import Beta

        return Beta(self.a, self.b, self.low, self.high)


@_registered
class GammaSpec(_Strict):
    dist: Literal["gamma"]
    shape: Annotated[Number, Field(gt=0)]
    scale: Annotated[Number, Field(gt=0)]
    loc: Number = 0.0

    def build(self):
        from riskplan.distributions import Gamma

        return Gamma(self.shape, self.scale, self.loc)


@_registered
class LaplaceSpec(_Strict):
    dist: Literal["laplace"]
    loc: Number = 0.0
    scale: Annotated[Number, Field(gt=0)]

    def build(self):
        from riskplan.distributions import Laplace

        return Laplace(self.loc, self.scale)


@_registered
class ExponentialSpec(_Strict):
    dist: Literal["exponential"]
    rate: Annotated[Number, Field(gt=0)] | None = None
    scale: Annotated[Number, Field(gt=0)] | None = None
    loc: Number = 0.0

    @model_validator(mode="after")
    def _one_of(self):
        if (self.rate is None) == (self.scale is None):
            raise ValueError("exponential needs exactly one of rate and scale")
        return self

    def build(self):
        from riskplan.distributions import Exponential

        if self.scale is not None:
            return Exponential(self.scale, self.loc)
        assert self.rate is not None  # the validator asks for exactly one
        return Exponential(1.0 / self.rate, self.loc)


@_registered
class TruncNormalSpec(_Strict):
    dist: Literal["truncnormal"]
    mean: Number = 0.0
    std: Annotated[Number, Field(gt=0, description="of the parent normal, before truncation")]
    low: Number = -math.inf
    high: Number = math.inf

    @model_validator(mode="after")
    def _mass(self):
        _ordered("truncnormal", self.low, self.high)
        from riskplan.distributions import TruncNormal

        if not TruncNormal(self.mean, self.std, self.low, self.high).mass() > 1e-12:
            raise ValueError(
                "truncnormal bounds exclude (numerically) all of the parent normal's mass: "
                "move low/high toward the mean or widen std"
            )
        return self

    def build(self):
        from riskplan.distributions import TruncNormal

        return TruncNormal(self.mean, self.std, self.low, self.high)


@_registered
class LogNormalSpec(_Strict):
    dist: Literal["lognormal"]
    mu: Number = 0.0
    sigma: Annotated[Number, Field(gt=0, description="std of log w")]

    def build(self):
        from riskplan.distributions import LogNormal

        return LogNormal(self.mu, self.sigma)


@_registered
class ConstantSpec(_Strict):
    dist: Literal["constant"]
    value: Number

    def build(self):
        from riskplan.distributions import Constant

        return Constant(self.value)


@_registered
class StudentTSpec(_Strict):
    dist: Literal["student_t"]
    df: Annotated[Number, Field(description="degrees of freedom; moments of order df and above are infinite")]
    loc: Number = 0.0
    scale: Annotated[Number, Field(gt=0)] = 1.0

    @model_validator(mode="after")
    def _variance(self):
        if not self.df > 2:
            raise ValueError(f"student_t needs df > 2 (got df={self.df:g}): with df <= 2 its variance is "
                             "infinite, and every bound needs E[q^2]")
        return self

    def build(self):
        from riskplan.distributions import StudentT

        return StudentT(self.df, self.loc, self.scale)


if TYPE_CHECKING:
    ComponentSpec = Any
else:  # a mixture's components: any distribution but a mixture
    ComponentSpec = Annotated[Union[tuple(DISTRIBUTIONS.values())], Field(discriminator="dist")]  # noqa: UP007

#: how far a mixture's weights may sum from 1 (rounding of weights written to a few digits)
WEIGHT_SUM_TOLERANCE = 1e-9


@_registered
class MixtureSpec(_Strict):
    dist: Literal["mixture"]
    weights: list[Annotated[Number, Field(gt=0)]] = Field(description="each component's probability; they sum to 1")
    components: list[ComponentSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _weights(self):
        if len(self.weights) != len(self.components):
            raise ValueError(f"mixture has {len(self.weights)} weights for {len(self.components)} components: "
                             "give one weight per component")
        total = math.fsum(self.weights)
        if abs(total - 1.0) > WEIGHT_SUM_TOLERANCE:
            raise ValueError(f"mixture weights must sum to 1 (got {total:.12g})")
        return self

    def build(self):
        from riskplan.distributions import Mixture

        total = math.fsum(self.weights)
        return Mixture(tuple(float(w) / total for w in self.weights), tuple(c.build() for c in self.components))


if TYPE_CHECKING:
    DistSpec = Any
else:
    DistSpec = Annotated[Union[tuple(DISTRIBUTIONS.values())], Field(discriminator="dist")]  # noqa: UP007

SUPPORTED_DISTRIBUTIONS = tuple(DISTRIBUTIONS)
NO_MOMENTS = {
    "cauchy": "it has no mean or variance",
    "levy": "it has no mean or variance",
    "pareto": "its higher moments may not exist",
}
#: names users write for a supported distribution
DISTRIBUTION_ALIASES = {
    "t": "student_t", "student": "student_t", "studentt": "student_t", "student-t": "student_t",
    "students_t": "student_t", "gaussian": "normal", "gauss": "normal", "gmm": "mixture",
    "gaussian_mixture": "mixture", "normal_mixture": "mixture",
}


def make_distribution(spec: Any):
    """The :mod:`riskplan.distributions` object of a validated spec."""
    return spec.build()


def _integer(value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError("expected a whole number, got a boolean")
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(f"expected a whole number, got {value:g}")
    return value


# --- the rest of the file ------------------------------------------------------------------


class Horizon(_Strict):
    steps: Annotated[int, BeforeValidator(_integer), Field(ge=1, le=10_000, description="number of steps T")]
    dt: Annotated[Number, Field(gt=0, description="time step; t = k*dt")]


class ControlSpec(_Strict):
    low: Number | None = None
    high: Number | None = None
    guess: Number | list[Number] | None = Field(
        None, description="initial guess: one number for all steps, or one per step"
    )

    @model_validator(mode="after")
    def _order(self):
        _ordered("control", self.low, self.high, strict=False)
        return self


#: how many moments of q the ``moments`` bound uses: 4, 6, 8, or the most the moment budget allows
Order = Literal[4, 6, 8, "auto"]
ORDER_DESCRIPTION = "with bound: moments, the number of moments of q used (4, 6, 8 or auto)"


class ObstacleSpec(_Strict):
    name: Identifier | None = None
    p: Expr = Field(description="unsafe set {p <= 0}; polynomial in states and parameters")
    risk: Risk | None = None
    bound: BoundName | None = None
    order: Order | None = Field(None, description=ORDER_DESCRIPTION)


class GoalSpec(_Strict):
    p: Expr = Field(description="goal set {p <= 0} at k = T; polynomial in states and parameters")
    risk: Risk | None = None
    bound: BoundName | None = None
    order: Order | None = Field(None, description=ORDER_DESCRIPTION)


class CostSpec(_Strict):
    stage: Expr | None = Field(None, description="E[stage] summed over k = 0..T-1")
    terminal: Expr | None = Field(None, description="E[terminal] at k = T")


class ProblemFile(_Strict):
    """A riskplan problem file."""

    model_config = ConfigDict(extra="forbid", title="riskplan problem file")

    name: str = "problem"
    horizon: Horizon | None = None
    states: Annotated[list[Identifier], Field(min_length=1)]
    controls: dict[Identifier, ControlSpec | None] = Field(default_factory=dict)
    noise: dict[Identifier, DistSpec] = Field(default_factory=dict)
    dynamics: dict[str, Expr] = Field(default_factory=dict)
    initial: dict[str, DistSpec] = Field(default_factory=dict)
    parameters: dict[Identifier, DistSpec] = Field(default_factory=dict)
    risk: Risk | None = Field(None, description="default risk for obstacles and goal")
    mission_risk: Risk | None = Field(
        None, description="Prob(any obstacle hit at any step k = 1..T) <= this, through Boole's inequality over "
        "per-step risks the optimizer allocates (each still capped by its obstacle's risk, if given)")
    bound: BoundName = Field("moments", description="vp | cantelli | moments: the default for the obstacles and "
                             "goal (moments: assumption-free; vp assumes a unimodal q)")
    order: Order = Field("auto", description=ORDER_DESCRIPTION)
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    goal: GoalSpec | None = None
    cost: CostSpec | None = None


def field_vocabulary() -> set[str]:
    """Every key the schema knows, for did-you-mean suggestions."""
    words: set[str] = set()
    models: list[type[BaseModel]] = [ProblemFile, Horizon, ControlSpec, ObstacleSpec, GoalSpec, CostSpec,
                                     *DISTRIBUTIONS.values()]
    for model in models:
        words |= set(model.model_fields)
    return words

