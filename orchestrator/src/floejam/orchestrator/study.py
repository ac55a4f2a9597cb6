"""``floejam study DIR``: a set of scenarios (one per ice condition), each spun up once per layout
seed and every design run from that spin-up's checkpoint, then the engineering report.

A study folder (``--out``) holds::

    study.json                     what the study is: its scenarios, seeds, designs, overrides
    seed_<k>/<condition>/scenario.toml   the scenario as run (seed k, geometry paths absolute)
    seed_<k>/<condition>/spinup/         the run folder of ``floejam spinup``
    seed_<k>/<condition>/<design>/       the run folder of ``floejam run --from`` for one design
    sensitivity/<variant>/<condition>/   with --sensitivity: seed 1 again under each variant
    report.md, report.html, report_figures/

A part (spin-up or design) is finished when its run folder is complete: ``summary.json`` is
written atomically as the run folder's last file and the RUNNING marker removed after it
(:func:`runfolder.status`). Running the same command again skips every finished part. A part
whose folder exists and is not complete (failed, interrupted, killed) is moved aside to
``<name>.unfinished-<n>`` (kept, not deleted) and run again.

``--sensitivity`` also runs, for layout seed 1, every condition and design again under each
variant of :data:`SENSITIVITY` (the contact stiffness times 4 and divided by 4, the other drag
convention, the tangential drag coefficient from the ice roughness, the other way the ice acts on
the water), and the report compares each with the base run. ``--conditions`` and ``--designs``
limit a study (and its variants) to some of its conditions and designs.

The environment variable ``FLOEJAM_TEST_STUDY_OVERRIDES`` (a JSON object of dotted scenario keys
and values, e.g. ``{"run.duration_s": 4}``; a key that is a condition's name holds an object of
keys for that condition only) changes the scenarios of the study. It exists so
that the tests can run a whole study in minutes; a study that uses it says so on stderr, in
study.json and at the top of the report, and a folder made with other overrides is refused.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from . import runfolder
from . import scenario as _scenario
from .launch import EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_REFUSED
from .progress import format_duration
from .runfolder import write_atomic
from .scenario import tomlwrite

CONDITIONS = ("single_layer", "double_layer", "mixture")
STUDY_FILE = "study.json"
TEST_OVERRIDES_ENV = "FLOEJAM_TEST_STUDY_OVERRIDES"


class StudyRefused(Exception):
    """The study cannot start; the message says why (exit status 2)."""


def _set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    node = data
    parts = dotted.split(".")
    for p in parts[:-1]:
        if not isinstance(node.get(p), dict):
            raise StudyRefused(f"${TEST_OVERRIDES_ENV}: {dotted}: {p!r} is not a table of the "
                               "scenario")
        node = node[p]
    node[parts[-1]] = value


def test_overrides() -> dict[str, Any]:
    text = os.environ.get(TEST_OVERRIDES_ENV)
    if not text:
        return {}
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise StudyRefused(f"${TEST_OVERRIDES_ENV} is not JSON: {exc}") from None
    if not isinstance(value, dict):
        raise StudyRefused(f"${TEST_OVERRIDES_ENV} must be a JSON object of dotted keys")
    return value


def roughness_drag_coefficient(data: dict[str, Any]) -> float:
    """The tangential drag coefficient (standard convention, on plan area) that gives the ice's
    own boundary shear: with the Manning formula on the ice's half of the flow,
    tau = rho g n_i^2 u^2 / R^(1/3), and tau = 0.5 rho C u^2, so C = 2 g n_i^2 / R^(1/3), with
    n_i = flow.ice_manning_n and R half the open-water depth over the thalweg at the structure
    station (the flow model's direct steady solve of the scenario)."""
    import numpy as np

    from floejam.hydraulics.scenario_adapter import model_from_scenario

    m = model_from_scenario(data)
    m.initialize()
    stage = np.asarray(m.outputs()["stage_m"], dtype=float)
    st = np.array([s.station_m for s in m.channel.sections])
    j = int(np.argmin(np.abs(st - float(data["spinup"]["structure_station_m"]))))
    depth = float(stage[j] - np.min(m.channel.sections[j].elevation_m))
    n = float(m.config.ice_manning_n)
    return 2.0 * m.config.gravity_ms2 * n * n / (0.5 * depth) ** (1.0 / 3.0)


def _other(value: str, choices: tuple[str, str]) -> str:
    return choices[1] if value == choices[0] else choices[0]


# name -> (what it changes, the overrides it makes of a resolved scenario)
SENSITIVITY: dict[str, tuple[str, Any]] = {
    "kn_x4": ("contact stiffness E_contact times 4",
              lambda d: {"contact.stiffness_modulus_pa": 4.0 * d["contact"]["stiffness_modulus_pa"]}),
    "kn_div4": ("contact stiffness E_contact divided by 4",
                lambda d: {"contact.stiffness_modulus_pa": d["contact"]["stiffness_modulus_pa"] / 4}),
    "drag_convention": ("the other drag convention (standard: 0.5 rho C A |u| u; seed_eq5: "
                        "without the 0.5, as eq. 5 is printed)",
                        lambda d: {"fluid.drag_convention": _other(
                            d["fluid"]["drag_convention"], ("standard", "seed_eq5"))}),
    "drag_tangential_roughness": (
        "tangential drag coefficient from the ice roughness, 2 g n_i^2 / R^(1/3), instead of the "
        "scenario's",
        lambda d: {"fluid.drag_tangential": roughness_drag_coefficient(d)}),
    "momentum_exchange": ("the other way the ice acts on the water (conveyance: the ice "
                          "roughness; dem_drag: the DEM's drag as the boundary shear, "
                          "momentum-consistent)",
                          lambda d: {"flow.momentum_exchange": _other(
                              d["flow"]["momentum_exchange"], ("conveyance", "dem_drag"))}),
}


def sensitivity_overrides(scen: _scenario.Scenario) -> dict[str, dict[str, Any]]:
    """Per variant, the scenario keys it changes and their values for this scenario."""
    data = json.loads(json.dumps(scen.data))
    return {name: fn(data) for name, (_, fn) in SENSITIVITY.items()}


def scenario_files(directory: Path, reduced: bool) -> dict[str, Path]:
    """The study's scenario of each ice condition, by condition name."""
    base = directory / "reduced" if reduced else directory
    if not directory.is_dir():
        raise StudyRefused(f"{directory}: not a folder (give the study folder, e.g. "
                           "scenarios/buckland)")
    found = {c: base / f"{c}.toml" for c in CONDITIONS if (base / f"{c}.toml").is_file()}
    if not found:
        raise StudyRefused(f"{base}: holds none of {', '.join(c + '.toml' for c in CONDITIONS)}")
    return found


def study_scenario(path: Path, seed: int, overrides: dict[str, Any],
                   variant: dict[str, Any] | None = None) -> _scenario.Scenario:
    """The scenario of one condition and seed: the file's (loading it makes the geometry file
    names absolute), with ``scenario.seed`` set and the test overrides applied, then a
    sensitivity variant's keys; validated again."""
    try:
        scen = _scenario.load(path)
    except _scenario.ScenarioError as exc:
        raise StudyRefused(str(exc)) from None
    data = json.loads(json.dumps(scen.data))
    data["scenario"]["seed"] = seed
    condition = path.stem
    for dotted, value in overrides.items():
        if dotted in CONDITIONS:
            if not isinstance(value, dict):
                raise StudyRefused(f"${TEST_OVERRIDES_ENV}: {dotted} must hold an object")
            if dotted == condition:
                for key, v in value.items():
                    _set_dotted(data, key, v)
        else:
            _set_dotted(data, dotted, value)
    for dotted, value in (variant or {}).items():
        _set_dotted(data, dotted, value)
    try:
        return _scenario.loads(tomlwrite.dumps(data), f"{path} (seed {seed})", scen.base_dir)
    except _scenario.ScenarioError as exc:
        raise StudyRefused(str(exc)) from None


def plan_parts(files: dict[str, Path], seeds: int, overrides: dict[str, Any],
               sensitivity: bool = False):
    """[(folder, seed, condition, scenario, variant overrides)] in the order they run: every
    seed, then with ``sensitivity`` seed 1 under each variant."""
    base = [(Path(f"seed_{k}") / c, k, c, study_scenario(p, k, overrides), {})
            for k in range(1, seeds + 1) for c, p in files.items()]
    if not sensitivity:
        return base
    out = list(base)
    for folder, k, c, scen, _ in base[:len(files)]:
        for name, values in sensitivity_overrides(scen).items():
            out.append((Path("sensitivity") / name / c, 1, c,
                        study_scenario(files[c], 1, overrides, values), values))
    return out


def _move_aside(folder: Path) -> Path:
    n = 1
    while (aside := folder.with_name(f"{folder.name}.unfinished-{n}")).exists():
        n += 1
    folder.rename(aside)
    return aside


def _part_args(scenario_path: Path, out: Path, threads: int | None, design: str | None = None,
               checkpoint: Path | None = None) -> argparse.Namespace:
    return argparse.Namespace(scenario=scenario_path, out=out, design=[design] if design else None,
                              from_checkpoint=checkpoint, connect=None, run_id=None,
                              threads=threads)


def _describe(study: dict[str, Any]) -> str:
    return ", ".join(f"{k}={study.get(k)}" for k in ("directory", "reduced", "seeds",
                                                      "overrides", "conditions_run",
                                                      "designs_run", "sensitivity"))


def _chosen(names: list[str] | None, known: list[str], what: str) -> list[str] | None:
    if not names:
        return None
    unknown = [n for n in names if n not in known]
    if unknown:
        raise StudyRefused(f"--{what} {' '.join(unknown)}: the study has {', '.join(known)}")
    return list(names)


def run_study(args: argparse.Namespace, stream=None) -> int:
    """The command; returns the exit status (codes as ``floejam run``'s)."""
    from . import launch

    stream = stream if stream is not None else sys.stderr
    try:
        if args.seeds < 1:
            raise StudyRefused(f"--seeds {args.seeds}: expected 1 or more")
        overrides = test_overrides()
        files = scenario_files(args.directory, args.reduced)
        only = _chosen(getattr(args, "conditions", None), list(files), "conditions")
        if only:
            files = {c: p for c, p in files.items() if c in only}
        parts = plan_parts(files, args.seeds, overrides, getattr(args, "sensitivity", False))
        every = sorted({d for *_, s, _ in parts for d in s.design_names()})
        designs = _chosen(getattr(args, "designs", None), every, "designs")
    except StudyRefused as exc:
        print(f"floejam study: {exc}", file=stream)
        return EXIT_REFUSED
    out = args.out or Path("runs") / (f"study-{args.directory.resolve().name}"
                                      + ("-reduced" if args.reduced else ""))
    study = {"directory": str(args.directory.resolve()), "reduced": bool(args.reduced),
             "seeds": args.seeds, "overrides": overrides,
             "conditions": {c: str(p.resolve()) for c, p in files.items()},
             "designs": {c: [d for d in s.design_names() if designs is None or d in designs]
                         for _, _, c, s, _ in parts},
             }
    if only:
        study["conditions_run"] = only
    if designs:
        study["designs_run"] = designs
    if getattr(args, "sensitivity", False):
        study["sensitivity"] = {
            name: {"what": SENSITIVITY[name][0],
                   "overrides": {c: v for f, _, c, _, v in parts
                                 if f.parts[:2] == ("sensitivity", name)}}
            for name in SENSITIVITY}
    existing = out / STUDY_FILE
    if existing.exists():
        try:
            before = json.loads(existing.read_text())
        except (OSError, ValueError) as exc:
            print(f"floejam study: {existing}: unreadable ({exc}); choose another --out",
                  file=stream)
            return EXIT_REFUSED
        if before != study:
            print(f"floejam study: {out} holds another study ({_describe(before)}); this one is "
                  f"{_describe(study)}; choose another --out", file=stream)
            return EXIT_REFUSED
    elif out.exists() and any(out.iterdir()):
        print(f"floejam study: {out} exists, is not empty and holds no {STUDY_FILE}; choose "
              "another --out", file=stream)
        return EXIT_REFUSED
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(existing, json.dumps(study, indent=2) + "\n")
    if overrides:
        print(f"floejam study: ${TEST_OVERRIDES_ENV} changes every scenario: "
              f"{json.dumps(overrides)} (a shortened study, for tests)", file=stream)

    todo = [(f, k, c, s, d) for f, k, c, s, _ in parts
            for d in ["spinup"] + [x for x in s.design_names() if designs is None or x in designs]]
    variants = (f", {len(SENSITIVITY)} sensitivity variants of seed 1"
                if getattr(args, "sensitivity", False) else "")
    print(f"floejam study: {len(parts)} spin-ups ({', '.join(files)}; seeds 1-{args.seeds}"
          f"{variants}) and {len(todo) - len(parts)} design runs in {out}"
          + (" (--report-only: none is run)" if getattr(args, "report_only", False) else ""),
          file=stream)
    if getattr(args, "report_only", False):
        todo = []
    total = len(todo)
    t0 = time.monotonic()
    ran_s: list[float] = []
    failures: list[str] = []
    for i, (rel, k, cond, scen, part) in enumerate(todo, 1):
        where = out / rel
        folder = where / part
        label = (f"[{i}/{total}] seed {k} {cond} {part}" if rel.parts[0] != "sensitivity"
                 else f"[{i}/{total}] sensitivity {rel.parts[1]} {cond} {part}")
        if runfolder.status(folder) == "complete":
            print(f"floejam study: {label}: finished before, skipped", file=stream)
            continue
        if part != "spinup" and runfolder.status(where / "spinup") != "complete":
            print(f"floejam study: {label}: skipped, the spin-up did not finish", file=stream)
            continue
        if folder.exists():
            aside = _move_aside(folder)
            print(f"floejam study: {label}: an unfinished folder was moved to {aside}",
                  file=stream)
        scenario_path = where / "scenario.toml"
        text = scen.to_toml()
        if not scenario_path.exists() or scenario_path.read_text() != text:
            write_atomic(scenario_path, text)
        left = total - i + 1
        eta = (f", about {format_duration(sum(ran_s) / len(ran_s) * left)} left at the mean "
               "part time so far" if ran_s else "")
        print(f"floejam study: {label} (elapsed {format_duration(time.monotonic() - t0)}{eta})",
              file=stream, flush=True)
        started = time.monotonic()
        if part == "spinup":
            rc = launch.run_command(_part_args(scenario_path, folder, args.threads), True)
        else:
            rc = launch.run_command(_part_args(scenario_path, folder, args.threads, part,
                                               where / "spinup" / "checkpoint" / "spinup.ckpt"))
        ran_s.append(time.monotonic() - started)
        if rc == EXIT_INTERRUPTED:
            print(f"floejam study: interrupted in {label}; run the same command again to go on "
                  "(finished parts are kept)", file=stream)
            return EXIT_INTERRUPTED
        if rc != EXIT_OK:
            failures.append(f"{label} (exit status {rc}, see {folder})")
            print(f"floejam study: {label} failed with exit status {rc}; going on with the "
                  "other parts", file=stream)
    from . import report

    try:
        paths = report.write_report(out, crushing_pressure_pa=args.crushing_pressure_pa)
    except report.ReportError as exc:
        print(f"floejam study: no report: {exc}", file=stream)
        return EXIT_FAILED
    print(f"floejam study: report {paths[0]} and {paths[1]} "
          f"({format_duration(time.monotonic() - t0)})", file=stream)
    if failures:
        print("floejam study: failed parts:\n  " + "\n  ".join(failures), file=stream)
        return EXIT_FAILED
    return EXIT_OK
