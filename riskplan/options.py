"""What a solve may be asked for beyond the problem file: one plain record shared by the
Python API, the CLI and the pipeline."""

from __future__ import annotations

from dataclasses import dataclass

from riskplan.errors import InputError

TRANSCRIPTION_CHOICES = ("auto", "single", "multiple")
ORDER_CHOICES = (4, 6, 8, "auto")


@dataclass(frozen=True)
class SolveOptions:
    """``starts``: how many starting points the main solve tries (None: one per way round
    the obstacles the deterministic twin crosses, or one when it crosses none); ``seed``
    draws the random ones; ``jobs``: processes that solve them (None: the cores, at most 8;
    the plan does not depend on it). On a long horizon the starts are made on the coarse
    horizon, whose plan is the fine solve's one start (``coarse``)."""

    transcription: str = "auto"
    max_iter: int = 1000
    starts: int | None = None
    seed: int = 0
    jobs: int | None = None
    verbose: bool = False
    bound: str | None = None   # every chance constraint's bound, instead of the file's
    order: int | str | None = None  # the moments bound's order (4, 6, 8 or "auto"), instead of the file's
    coarse: bool = True        # a long horizon starts from a coarse horizon's plan (riskplan.solve.coarse)
    method: str = "moments"    # moments (certified) | gaussian | scenario (baselines, see riskplan.methods)
    scenarios: int | None = None  # the scenario method's samples (None: its default)


    def __post_init__(self) -> None:
        if self.transcription not in TRANSCRIPTION_CHOICES:
            raise InputError(f"transcription must be {', '.join(TRANSCRIPTION_CHOICES[:-1])} or "
                             f"{TRANSCRIPTION_CHOICES[-1]} (got '{self.transcription}')")
        self._check_method()
        for name in ("max_iter", "starts", "jobs", "scenarios"):
            if getattr(self, name) is not None:
                check_whole(name, getattr(self, name), 1)
        check_whole("seed", self.seed, 0)
        if self.order is not None and self.order not in ORDER_CHOICES:
            raise InputError(f"order must be 4, 6, 8 or auto (got {self.order!r})")
        if self.bound is not None:
            from riskplan.bounds import BOUNDS

            if self.bound not in BOUNDS:
                raise InputError(f"unknown bound '{self.bound}'", hint="bounds: " + ", ".join(BOUNDS))

    def _check_method(self) -> None:
        from riskplan.methods import METHODS

        if self.method not in METHODS:
            raise InputError(f"unknown method '{self.method}'", hint="methods: " + ", ".join(METHODS))
        if self.method != "moments":
            given = [flag for flag, value in (("--bound", self.bound), ("--order", self.order)) if value is not None]
            if given:
                raise InputError(f"{' and '.join(given)} set the moment bound, which the {self.method} method "
                                 "does not use", hint="drop it, or use --method moments")
        if self.scenarios is not None and self.method != "scenario":
            raise InputError("--scenarios is the scenario method's number of samples",
                             hint="add --method scenario, or drop --scenarios")


def check_whole(name: str, value: object, least: int) -> None:
    """``value`` is a whole number >= ``least`` (not a bool, not a float), else an InputError
    naming it: the API's arguments are checked as the CLI's are."""
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < least:
        raise InputError(f"{name} must be a whole number >= {least} (got {value!r})")
