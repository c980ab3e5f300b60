"""usdgaze's rules as a validator in ``pxr.UsdValidation`` (keyword ``usdgaze``), and a
runner for USD's own validators beside them."""

from __future__ import annotations

from pxr import Sdf, Usd, UsdValidation

# the GazeAPI plugin, so stages opened after this import know the schema without
# PXR_PLUGINPATH_NAME (USD reads plugins when its schema registry is first used)
import usdgaze.usd.schema  # noqa: F401
from usdgaze.validate.rules import ERROR, Finding, apply_rules

VALIDATOR_NAME = "usdgaze:GazeRules"
KEYWORD = "usdgaze"
_SEVERITY = {ERROR: UsdValidation.ValidationErrorType.Error}


def _stage_task(stage: Usd.Stage, time_range=None):
    from usdgaze.validate.data import read_from_stage

    data = read_from_stage(stage)
    if not data.eyes and data.provenance is None:
        return []  # not a gaze layer or shot: nothing of usdgaze's to check
    errors = []
    for f in apply_rules(data):
        path = Sdf.Path(f.prim.split(",")[0]) if f.prim.startswith("/") else \
            Sdf.Path.absoluteRootPath
        errors.append(UsdValidation.ValidationError(
            f.rule, _SEVERITY.get(f.severity, UsdValidation.ValidationErrorType.Warn),
            [UsdValidation.ValidationErrorSite(stage, path)], f"{f.rule} {f.describe()}"))
    return errors


def register() -> None:
    """Register once per process (the registry is a singleton)."""
    registry = UsdValidation.ValidationRegistry()
    if registry.HasValidator(VALIDATOR_NAME):
        return
    metadata = UsdValidation.ValidatorMetadata(
        name=VALIDATOR_NAME,
        doc="usdgaze gaze-layer rules (schemas/gaze_rules.json): channels, ranges, frame "
            "coverage, angular speed, vergence, provenance.",
        keywords=[KEYWORD])
    registry.RegisterStageValidator(metadata, _stage_task)


_USD_SEVERITY = {
    UsdValidation.ValidationErrorType.Error: "error",
    UsdValidation.ValidationErrorType.Warn: "warning",
}


def usd_builtin_findings(stage: Usd.Stage) -> list[Finding]:
    """USD's own validators (all but usdgaze's) on the stage, as findings."""
    registry = UsdValidation.ValidationRegistry()
    validators = [v for v in registry.GetOrLoadAllValidators()
                  if KEYWORD not in v.GetMetadata().GetKeywords()]
    findings = []
    for e in UsdValidation.ValidationContext(validators).Validate(stage):
        severity = _USD_SEVERITY.get(e.GetType())
        if severity is None:
            continue
        validator = e.GetValidator()
        name = validator.GetMetadata().name if validator else e.GetName()
        sites = e.GetSites()
        prim = str(sites[0].GetPrim().GetPath()) if sites and sites[0].GetPrim() else ""
        findings.append(Finding(severity, str(name), e.GetMessage(), prim=prim))
    return findings


register()
