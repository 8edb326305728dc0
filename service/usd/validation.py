"""Validation of USD stages with OpenUSD's own validators (``pxr.UsdValidation``)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from pxr import Usd, UsdValidation

__all__ = ["ValidationProblem", "validate_stage", "validation_errors"]


@dataclass(frozen=True)
class ValidationProblem:
    """One finding of a validator: its severity (``error``, ``warn``, ``info``), name and where."""

    severity: str
    name: str
    message: str
    sites: tuple[str, ...]

    def __str__(self) -> str:
        where = f" at {', '.join(self.sites)}" if self.sites else ""
        return f"{self.severity}: {self.name}{where}: {self.message}"


@cache
def _context() -> UsdValidation.ValidationContext:
    # Loading every validator plugin takes a while; one context serves the whole process.
    return UsdValidation.ValidationContext(
        UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    )


def _severity(error: UsdValidation.ValidationError) -> str:
    kind = error.GetType()
    if kind == UsdValidation.ValidationErrorType.Error:
        return "error"
    if kind == UsdValidation.ValidationErrorType.Warn:
        return "warn"
    return "info"


def _site(site: UsdValidation.ValidationErrorSite) -> str:
    if site.IsPrim() or site.IsProperty():
        return str(site.GetPrim().GetPath() if site.IsPrim() else site.GetProperty().GetPath())
    return str(site.GetLayer().identifier) if site.GetLayer() else ""


def validate_stage(stage: Usd.Stage) -> list[ValidationProblem]:
    """Every finding of all registered validators on a composed stage."""
    return [
        ValidationProblem(
            severity=_severity(e),
            name=str(e.GetName()),
            message=str(e.GetMessage()),
            sites=tuple(s for s in (_site(site) for site in e.GetSites()) if s),
        )
        for e in _context().Validate(stage)
    ]


def validation_errors(stage: Usd.Stage) -> list[ValidationProblem]:
    """Only the findings of severity ``error``."""
    return [p for p in validate_stage(stage) if p.severity == "error"]
