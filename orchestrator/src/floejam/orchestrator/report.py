"""The engineering report of a study folder (``floejam study``): ``report.md``, ``report.html``
and the figures in ``report_figures/``.

Everything is computed from the finished run folders, so the report can be written again at any
time (``floejam study DIR --report-only``). What each number is:

- **Peak force (raw)**: the largest per-window maximum of a pier's force magnitude. The DEM node
  takes each window's maximum from its full-rate pier series (``outputs.pier_series_interval_s``),
  so this is the peak of the full-rate series.
- **Peak filtered at 0.1 s**: the largest magnitude of the force vector averaged over 0.1 s,
  from the full-rate series ``<design>/pier_series.csv`` where the run folder has it (a DEM node
  and orchestrator that write it); otherwise left out, and said so.
- **Peak of the window mean**: the largest 1 s window mean of a pier's force magnitude, from the
  per-window values every run folder has (a 1 s box, sampled once a window). The peak of a
  0.1 s moving average lies between it and the raw peak.
- **Mean force**: the time mean of the window-mean force magnitude, the largest over the piers.
- **Peak overturning moment**: the largest per-window maximum about a pier's base.
- **Impulse**: per window and pier, the time integral of the force magnitude.
- **Ice passed**: floes and solid ice volume that crossed the bridge line during the design run.
- **Jam**: see :func:`detect_jam`.
- **AASHTO LRFD 3.9.2.2 crushing force** ``F = Ca p t w``, ``Ca = sqrt(5 t / w + 1)``: the force of
  an ice sheet crushing against a pier of width ``w``. The simulated floes are rigid and never
  crush, so this is a different mechanism and is shown beside the simulated load, not as its
  check.
"""
from __future__ import annotations

import base64
import csv
import html
import json
import math
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import ice_at_piers as _at_piers
from . import jam as _jam
from . import runfolder
from . import scenario as _scenario

# AASHTO LRFD Bridge Design Specifications, article 3.9.2.2, effective ice crushing strength p:
# 8 ksf (0.38 MPa) where the ice breaks up at melting temperature and is substantially
# disintegrated, 16 ksf (0.77 MPa) where it breaks up at melting temperature and moves in large
# pieces that are internally sound, 24 and 32 ksf for breakup or movement well below melting.
# The default is the 16 ksf case, a spring breakup with sound floes such as the study's.
KSF_PA = 47880.26
DEFAULT_CRUSHING_PRESSURE_PA = 16 * KSF_PA
JAM_STOPPED_S = _jam.STOPPED_S
JAM_STOPPED_SPEED_MS = _jam.STOPPED_SPEED_MS
FIG_DIR = "report_figures"


class ReportError(Exception):
    """No report can be written; the message says why."""


def aashto_crushing_force_N(thickness_m: float, width_m: float, pressure_pa: float) -> float:
    """AASHTO LRFD 3.9.2.2 (crushing): F = Ca p t w with Ca = (5 t / w + 1)^0.5."""
    if thickness_m <= 0 or width_m <= 0 or pressure_pa <= 0:
        raise ValueError("thickness, width and pressure must be > 0")
    return math.sqrt(5.0 * thickness_m / width_m + 1.0) * pressure_pa * thickness_m * width_m


def _read_csv(path: Path) -> list[dict[str, float]]:
    if not path.is_file():
        return []
    with path.open(newline="") as fh:
        out = []
        for row in csv.DictReader(fh):
            rec = {}
            for k, v in row.items():
                try:
                    rec[k] = float(v)
                except (TypeError, ValueError):
                    rec[k] = math.nan
            out.append(rec)
        return out


@dataclass
class Part:
    """One finished design run of one seed and condition."""
    seed: int
    condition: str
    design: str
    folder: Path
    summary: dict[str, Any]
    piers: list[dict[str, Any]]
    loads: list[dict[str, float]] = field(default_factory=list)
    series: list[dict[str, float]] = field(default_factory=list)
    metrics: list[dict[str, float]] = field(default_factory=list)
    sections: list[dict[str, float]] = field(default_factory=list)
    structure_station_m: float | None = None
    thickness_m: float = 1.0
    variant: str = ""        # a sensitivity variant's name; "" for the study itself
    _filtered: dict | None = field(default=None, repr=False, compare=False)

    def filtered(self) -> dict[int, tuple[Any, Any, Any]]:
        """filtered_series of the full-rate pier series, computed once (the numbers and the
        figures both use it); {} without a series."""
        if self._filtered is None:
            self._filtered = filtered_series(self.series) if self.series else {}
        return self._filtered

    # -- per-window series over the design's piers
    def times(self) -> list[float]:
        return sorted({r["t_s"] for r in self.loads})

    def per_window(self, column: str, how=max) -> list[float]:
        by_t: dict[float, list[float]] = defaultdict(list)
        for r in self.loads:
            by_t[r["t_s"]].append(r[column])
        return [how(by_t[t]) for t in sorted(by_t)]


FILTER_S = 0.1               # the filter of the peaks (a moving average of the full-rate series)


def filtered_series(series: list[dict[str, float]], window_s: float = FILTER_S
                    ) -> dict[int, tuple[Any, Any, Any]]:
    """Per pier of a full-rate pier series (``pier_series.csv``: t_s, pier, force_x_N, ...): the
    sample times, the force magnitude, and the magnitude of the force vector averaged over
    ``window_s`` (a trailing moving average of whole windows of samples; NaN before the first
    full window)."""
    import numpy as np

    by_pier: dict[int, list[dict[str, float]]] = defaultdict(list)
    for r in series:
        by_pier[int(r["pier"])].append(r)
    out = {}
    for pier, rows in sorted(by_pier.items()):
        rows.sort(key=lambda r: r["t_s"])
        t = np.array([r["t_s"] for r in rows])
        f = np.array([[r["force_x_N"], r["force_y_N"], r["force_z_N"]] for r in rows])
        filt = np.full(t.size, np.nan)
        if t.size >= 2:
            k = max(1, int(round(window_s / float(np.median(np.diff(t))))))
            if t.size >= k:
                c = np.vstack([np.zeros(3), np.cumsum(f, axis=0)])
                filt[k - 1:] = np.linalg.norm((c[k:] - c[:-k]) / k, axis=1)
        out[pier] = (t, np.linalg.norm(f, axis=1), filt)
    return out


def moving_average_peak_N(series: list[dict[str, float]], window_s: float = FILTER_S,
                          filtered: dict | None = None) -> float:
    """The largest magnitude of the force vector averaged over ``window_s`` (a trailing moving
    average of whole windows of samples), over the piers of a full-rate pier series
    (``filtered``: its filtered_series at ``window_s``, when already computed)."""
    import numpy as np

    peak = 0.0
    for _, _, filt in (filtered if filtered is not None else filtered_series(series, window_s)).values():
        if np.isfinite(filt).any():
            peak = max(peak, float(np.nanmax(filt)))
    return peak


def _load_part(seed: int, condition: str, design: str, folder: Path, variant: str = "") -> Part:
    summary = json.loads((folder / runfolder.SUMMARY).read_text())["designs"][design]
    scen = _scenario.loads((folder / runfolder.SCENARIO).read_text(), str(folder))
    piers = [] if design == _scenario.BASELINE else list(scen["designs"][design]["piers"])
    thickness = max((p["thickness_m"] for p in scen["ice"]["populations"]), default=1.0)
    return Part(seed, condition, design, folder, summary, piers,
                _read_csv(folder / design / "pier_loads.csv"),
                _read_csv(folder / design / "pier_series.csv"),
                _read_csv(folder / design / "dem_metrics.csv"),
                _read_csv(folder / design / "sections.csv"),
                scen["spinup"].get("structure_station_m"), thickness, variant)


def _design_runs(cond_dir: Path):
    """The complete design run folders of one condition's folder (not the spin-up, not a folder
    moved aside)."""
    for run in sorted(p for p in cond_dir.iterdir() if p.is_dir()):
        if run.name != "spinup" and "." not in run.name and runfolder.status(run) == "complete":
            yield run


def finished_parts(study: Path) -> list[Part]:
    parts = []
    for seed_dir in sorted(study.glob("seed_*")):
        try:
            seed = int(seed_dir.name.split("_", 1)[1])
        except ValueError:
            continue
        for cond_dir in sorted(p for p in seed_dir.iterdir() if p.is_dir()):
            parts += [_load_part(seed, cond_dir.name, run.name, run)
                      for run in _design_runs(cond_dir)]
    return parts


def sensitivity_parts(study: Path) -> list[Part]:
    """The finished design runs of the sensitivity variants (seed 1)."""
    parts = []
    for var_dir in sorted(p for p in (study / "sensitivity").glob("*") if p.is_dir()):
        for cond_dir in sorted(p for p in var_dir.iterdir() if p.is_dir()):
            parts += [_load_part(1, cond_dir.name, run.name, run, var_dir.name)
                      for run in _design_runs(cond_dir)]
    return parts


# ------------------------------------------------------------------------------ jam detection
def detect_jam(part: Part, stopped_s: float = JAM_STOPPED_S,
               speed_ms: float = JAM_STOPPED_SPEED_MS) -> dict[str, Any]:
    """Whether the ice jammed at the bridge in one design run (the criterion of :mod:`.jam`) and
    the model time the stop began. A summary written by ``floejam run`` carries the verdict it
    reached window by window, which is used as it is; for an older folder the criterion is applied
    to the part's ``sections.csv`` (its output interval, so a stop can start a little later)."""
    own = part.summary.get("jam")
    if (isinstance(own, dict) and "jammed" in own and stopped_s == JAM_STOPPED_S
            and speed_ms == JAM_STOPPED_SPEED_MS):
        return {"jammed": own["jammed"], "formed_t_s": own.get("formed_t_s"),
                "why": own.get("why", "")}
    if part.structure_station_m is None or not part.sections:
        return {"jammed": False, "formed_t_s": None, "why": "no sections or no bridge station"}
    by_t: dict[float, list[dict[str, float]]] = defaultdict(list)
    for r in part.sections:
        by_t[r["t_s"]].append(r)
    passed = {r["t_s"]: r["bridge_passed_floes"] for r in part.metrics}
    watch = _jam.JamWatch(part.structure_station_m, stopped_s, speed_ms)
    for t in sorted(by_t):
        rows = by_t[t]
        watch.observe(t, [r["station_m"] for r in rows], [r["covered_width_m"] for r in rows],
                      [r["ice_velocity_ms"] for r in rows],
                      [r["solid_ice_volume_per_length_m3pm"] for r in rows],
                      passed.get(t, math.nan))
    v = watch.verdict()
    return {"jammed": bool(v["jammed"]), "formed_t_s": v["formed_t_s"], "why": v["why"]}


# ------------------------------------------------------------------------------ numbers
def _cv(values: list[float]) -> float:
    if len(values) < 2:
        return math.nan
    m = sum(values) / len(values)
    if m == 0:
        return math.nan
    var = sum((v - m) ** 2 for v in values) / (len(values) - 1)
    return math.sqrt(var) / m


def part_numbers(p: Part) -> dict[str, Any]:
    s = p.summary
    out: dict[str, Any] = {
        "piers": len(p.piers),
        "peak_force_raw_N": s.get("peak_force_N", 0.0),
        "peak_window_mean_force_N": max((r["mean_force_horizontal_N"] for r in p.loads),
                                        default=0.0),
        # the 0.1 s moving-average peak, where the folder has the full-rate series
        "peak_filtered_force_N": moving_average_peak_N(p.series, filtered=p.filtered()) if p.series else None,
        "mean_force_N": s.get("mean_force_N", 0.0),
        "peak_moment_Nm": s.get("peak_overturning_moment_Nm", 0.0),
        "peak_window_impulse_Ns": max((r["impulse_Ns"] for r in p.loads), default=0.0),
        "ice_passed_floes": s.get("ice_passed_floes", 0),
        "ice_passed_m3": s.get("ice_passed_solid_volume_m3", 0.0),
        "simulated_s": s.get("simulated_s", 0.0),
        "wall_s": s.get("wall_s", 0.0),
    }
    total_impulse = p.per_window("impulse_Ns", how=sum) if p.loads else []
    out["impulse_cv"] = _cv(total_impulse)
    out.update(detect_jam(p))
    at = _at_piers.design_at_piers(p.folder / p.design, p.piers)
    out["at_piers"] = at
    return out


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        if unit == "kN":
            return f"{v / 1e3:.3g}"
        if unit == "kNm":
            return f"{v / 1e3:.3g}"
        return f"{v:.3g}"
    return str(v)


# ------------------------------------------------------------------------------ figures
def _figures(p: Part, fig_dir: Path) -> list[tuple[str, str]]:
    """Loads, moment, direction and passage of one design; returns (file, caption) pairs."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    name = f"seed{p.seed}_{p.condition}_{p.design}"
    out = []
    fig, ax = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    full = p.filtered()
    if p.loads:
        for j in range(len(p.piers)):
            rows = [r for r in p.loads if int(r["pier"]) == j]
            t = [r["t_s"] for r in rows]
            if j in full:
                ts, raw, filt = full[j]
                ax[0, 0].plot(ts, raw / 1e3, lw=0.4, alpha=0.45, label=f"pier {j}")
                ax[0, 0].plot(ts, filt / 1e3, lw=0.9, color=ax[0, 0].lines[-1].get_color())
            else:
                ax[0, 0].plot(t, [r["max_force_N"] / 1e3 for r in rows], lw=0.8,
                              label=f"pier {j}")
            ax[0, 0].plot(t, [r["mean_force_horizontal_N"] / 1e3 for r in rows], lw=0.8,
                          ls=":", color=ax[0, 0].lines[-1].get_color())
            ax[0, 1].plot(t, [r["mean_force_direction_deg"] if r["mean_force_horizontal_N"] > 0
                              else math.nan for r in rows], ".", ms=2)
            ax[1, 0].plot(t, [r["max_overturning_moment_Nm"] / 1e3 for r in rows], lw=0.8)
        if len(p.piers) <= 4:
            ax[0, 0].legend(fontsize=7)
    ax[0, 0].set_ylabel(f"force (kN): full rate (faint), {FILTER_S:g} s filtered, dotted "
                        "1 s window mean" if full else
                        "force (kN): window max, dotted window mean", fontsize=8)
    ax[0, 1].set_ylabel("direction of the window-mean force (deg from +x)")
    ax[1, 0].set_ylabel("overturning moment, window max (kN m)")
    if p.metrics:
        n0 = p.metrics[0]["bridge_passed_floes"]
        v0 = p.metrics[0]["bridge_passed_solid_ice_volume_m3"]
        t = [r["t_s"] for r in p.metrics]
        ax[1, 1].plot(t, [r["bridge_passed_floes"] - n0 for r in p.metrics], label="floes")
        ax2 = ax[1, 1].twinx()
        ax2.plot(t, [r["bridge_passed_solid_ice_volume_m3"] - v0 for r in p.metrics],
                 color="tab:red", lw=0.8)
        ax2.set_ylabel("solid ice passed (m3)", color="tab:red")
    ax[1, 1].set_ylabel("floes passed the bridge line")
    for a in ax[1]:
        a.set_xlabel("model time (s)")
    fig.suptitle(f"{p.condition}, {p.design}, seed {p.seed}")
    fig.tight_layout()
    fname = f"{name}_loads.png"
    fig.savefig(fig_dir / fname, dpi=90)
    plt.close(fig)
    out.append((fname, f"{p.condition}, {p.design}, seed {p.seed}: pier force (full rate, "
                       f"{FILTER_S:g} s filtered and 1 s window mean), its direction, "
                       "overturning moment, ice passage"))
    return out


def _stage_figure(parts: list[Part], fig_dir: Path) -> tuple[str, str] | None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not parts or not parts[0].sections:
        return None
    p0 = parts[0]
    fig, ax = plt.subplots(figsize=(9, 4))
    for p in parts:
        times = sorted({r["t_s"] for r in p.sections})
        last = [r for r in p.sections if r["t_s"] == times[-1]]
        ax.plot([r["station_m"] for r in last], [r["stage_m"] for r in last], lw=0.9,
                label=f"{p.design}, t = {times[-1]:g} s")
    first = [r for r in p0.sections if r["t_s"] == min(r["t_s"] for r in p0.sections)]
    ax.plot([r["station_m"] for r in first], [r["stage_m"] for r in first], "k:", lw=0.9,
            label=f"start of the designs, t = {first[0]['t_s']:g} s")
    if p0.structure_station_m is not None:
        ax.axvline(p0.structure_station_m, color="grey", lw=0.6)
    ax.set_xlabel("station (m)")
    ax.set_ylabel("stage (m)")
    ax.legend(fontsize=7)
    ax.set_title(f"{p0.condition}, seed {p0.seed}: stage profiles at the end of each design")
    fig.tight_layout()
    fname = f"seed{p0.seed}_{p0.condition}_stage.png"
    fig.savefig(fig_dir / fname, dpi=90)
    plt.close(fig)
    return fname, (f"{p0.condition}, seed {p0.seed}: stage along the reach at the start of the "
                   "designs and at the end of each (grey line: upstream bridge line)")


# ------------------------------------------------------------------------------ the document
class Doc:
    """Blocks rendered both as Markdown and as self-contained HTML."""

    def __init__(self):
        self.blocks: list[tuple] = []

    def h(self, level: int, text: str):
        self.blocks.append(("h", level, text))

    def p(self, text: str):
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list[str]]):
        self.blocks.append(("table", header, rows))

    def img(self, path: str, caption: str):
        self.blocks.append(("img", path, caption))

    def markdown(self) -> str:
        out = []
        for b in self.blocks:
            if b[0] == "h":
                out.append("#" * b[1] + " " + b[2])
            elif b[0] == "p":
                out.append(b[1])
            elif b[0] == "table":
                out.append("| " + " | ".join(b[1]) + " |")
                out.append("|" + "---|" * len(b[1]))
                out += ["| " + " | ".join(r) + " |" for r in b[2]]
            else:
                out.append(f"![{b[2]}]({b[1]})\n\n*{b[2]}*")
            out.append("")
        return "\n".join(out)

    def html(self, base: Path) -> str:
        out = ["<!DOCTYPE html><html><head><meta charset='utf-8'><title>floejam study report"
               "</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
               "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #bbb;"
               "padding:2px 6px}img{max-width:100%}</style></head><body>"]
        for b in self.blocks:
            if b[0] == "h":
                out.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
            elif b[0] == "p":
                out.append(f"<p>{html.escape(b[1])}</p>")
            elif b[0] == "table":
                out.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in b[1])
                           + "</tr>")
                out += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                        for r in b[2]]
                out.append("</table>")
            else:
                data = base64.b64encode((base / b[1]).read_bytes()).decode("ascii")
                out.append(f"<figure><img src='data:image/png;base64,{data}' alt='"
                           f"{html.escape(b[2])}'><figcaption>{html.escape(b[2])}</figcaption>"
                           "</figure>")
        out.append("</body></html>")
        return "\n".join(out)


def _particle_files(study: Path) -> str:
    """The floes of each spin-up checkpoint as .vtp (and a .pvd) under paraview/; the text
    that says what was written."""
    from . import particles

    written, problems = [], []
    for ckpt in sorted(study.glob("seed_*/*/spinup/checkpoint/spinup.ckpt")):
        spin = ckpt.parent.parent
        if runfolder.status(spin) != "complete":
            continue
        name = f"{spin.parent.parent.name}_{spin.parent.name}"
        try:
            floes = particles.floes_of_checkpoint(ckpt, spin / runfolder.SCENARIO)
        except (particles.ParticlesError, ImportError, OSError, ValueError, KeyError) as exc:
            problems.append(f"{name}: {exc}")
            continue
        out = study / "paraview"
        particles.write_vtp(out / f"{name}.vtp", {k: v for k, v in floes.items() if k != "t_s"})
        particles.write_pvd(out / f"{name}.pvd", [(float(floes["t_s"][0]), f"{name}.vtp")])
        written.append(f"paraview/{name}.pvd ({len(floes['radius_m'])} floes at t = "
                       f"{floes['t_s'][0]:g} s)")
    text = ("The floes at each spin-up's checkpoint, where every design starts (the DEM node "
            "writes no particle series during a run yet, so this one frame per spin-up is all a "
            "study folder holds). Point data radius_m, thickness_m, axis (disk normal) and "
            "orientation (quaternion w, x, y, z): a Glyph filter with a cylinder source, "
            "oriented by axis and scaled by radius_m, draws disks. ")
    text += ("Written: " + "; ".join(written) + ".") if written else "None written."
    if problems:
        text += " Not written: " + "; ".join(problems) + "."
    return text


def _plan_figures(study: Path, info: dict[str, Any], fig_dir: Path, d: "Doc") -> None:
    """The seed's figures 1 to 5 from the scenarios as run: each ice condition's layout in its
    rectangle before clipping (the lowest seed), and the reach with every design's bridge lines
    and piers. Drawn by the DEM component (floejam.dem.figures) where it is installed."""
    d.h(2, "The ice layouts and the reach")
    try:
        from floejam.dem import figures as dem_figures
    except ImportError as exc:
        d.p(f"Not drawn: the DEM component is not installed here ({exc}).")
        return
    import tomllib

    drawn_reach = False
    for cond in info.get("conditions", {}):
        found = sorted(study.glob(f"seed_*/{cond}/{runfolder.SCENARIO}"),
                       key=lambda q: int(q.parent.parent.name.split("_", 1)[1])
                       if q.parent.parent.name.split("_", 1)[1].isdigit() else 1 << 30)
        if not found:
            continue
        path = found[0]
        seed = path.parent.parent.name.split("_", 1)[1]
        try:
            data = tomllib.loads(path.read_text())
            name = dem_figures.plot_scenario_layout(data, fig_dir / f"layout_{cond}.png")
            d.img(f"{FIG_DIR}/{name}", f"{cond}, layout seed {seed}: the floes in the layout "
                  "rectangle before it is clipped to the channel (one colour per floe size, "
                  "darker for upper layers; the seed's figures 1 to 3)")
            if not drawn_reach:
                name = dem_figures.plot_reach(data, fig_dir / "reach.png")
                d.img(f"{FIG_DIR}/{name}", "The reach in plan with where the ice rectangle lies "
                      "and every design's bridge lines, and per design a close-up of its piers "
                      "to scale (the seed's figures 4 and 5)")
                drawn_reach = True
        except Exception as exc:  # a picture that cannot be drawn must not stop the report
            d.p(f"{cond}: the layout or reach figure was not drawn ({type(exc).__name__}: {exc}).")


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else math.nan


SENSITIVITY_COLUMNS = (("peak_force_raw_N", "raw peak", "kN"),
                       ("peak_window_mean_force_N", "window-mean peak", "kN"),
                       ("mean_force_N", "mean force", "kN"),
                       ("peak_window_impulse_Ns", "peak window impulse", "kN"),
                       ("impulse_cv", "impulse CV", ""))


def _sensitivity_section(d: "Doc", info: dict[str, Any], numbers: dict, parts: list[Part]) -> None:
    d.h(2, "Sensitivity (seed 1)")
    d.p("Seed 1 of each condition and design run again under each variant; each figure beside "
        "its ratio to the same design of the study itself (seed 1). Forces in kN. The variants: "
        + "; ".join(f"{name}: {v['what']} ({json.dumps(v['overrides'])})"
                    for name, v in info["sensitivity"].items()) + ".")
    rows = []
    for p in sorted(parts, key=lambda q: (q.variant, q.condition, q.design)):
        n = part_numbers(p)
        base = numbers.get((1, p.condition, p.design))
        row = [p.variant, p.condition, p.design]
        for key, _, unit in SENSITIVITY_COLUMNS:
            ratio = _ratio(n[key], base[key]) if base is not None else None
            row += [_fmt(n[key], unit), _fmt(ratio)]
        row += [str(n["ice_passed_floes"]), _fmt(n["jammed"]),
                "-" if base is None else _fmt(base["jammed"])]
        rows.append(row)
    if rows:
        header = ["variant", "ice", "design"]
        for _, label, _ in SENSITIVITY_COLUMNS:
            header += [label, "/ base"]
        d.table(header + ["floes passed", "jammed", "base jammed"], rows)
    else:
        d.p("No sensitivity run has finished yet.")


def write_report(study: Path, crushing_pressure_pa: float | None = None,
                 figures: bool = True) -> tuple[Path, Path]:
    """Write report.md, report.html and the figures of a study folder; returns the two paths."""
    study = Path(study)
    p_pa = DEFAULT_CRUSHING_PRESSURE_PA if crushing_pressure_pa is None else crushing_pressure_pa
    if not p_pa > 0:
        raise ReportError(f"crushing pressure {p_pa!r} Pa: expected a number > 0")
    try:
        info = json.loads((study / "study.json").read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{study}: no readable study.json ({exc})") from None
    parts = finished_parts(study)
    fig_dir = study / FIG_DIR
    fig_dir.mkdir(exist_ok=True)
    numbers = {(p.seed, p.condition, p.design): part_numbers(p) for p in parts}

    d = Doc()
    d.h(1, "Bridge study report")
    d.p(f"Study folder {study}; scenarios from {info['directory']}"
        f"{' (reduced)' if info['reduced'] else ''}; layout seeds 1 to {info['seeds']}; written "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.")
    if info.get("overrides"):
        d.p("SHORTENED STUDY: every scenario was changed by the test overrides "
            f"{json.dumps(info['overrides'])}. Its numbers show that the study runs, not what "
            "the bridge designs do.")
    expected = sum(len(v) for v in info["designs"].values()) * info["seeds"]
    d.p(f"Finished design runs: {len(parts)} of {expected}.")
    if not parts:
        d.p("No design run has finished yet.")

    d.h(2, "Design comparison")
    d.p("Forces in kN, moments in kN m, per design the largest over its piers. Raw peak: the "
        "largest full-rate force (each window's maximum of the DEM's full-rate pier series). "
        f"Peak {FILTER_S:g} s filtered: the largest magnitude of the force vector averaged over "
        f"{FILTER_S:g} s, from the full-rate series (pier_series.csv) where the run folder has "
        "it, '-' where it has not. Window-mean peak: the largest 1 s window mean, from the "
        "per-window values every run folder has (the peak of a 0.1 s moving average lies "
        "between it and the raw peak). Jam: ice at the bridge (the "
        f"{_jam.BRIDGE_REACH_M:g} m above the upstream line) slower than {JAM_STOPPED_SPEED_MS:g} "
        f"m/s for {JAM_STOPPED_S:g} s with no floe passing and the solid ice in the "
        f"{_jam.UPSTREAM_REACH_M:g} m above growing; 'when' is the start of that interval, model "
        "time.")
    header = ["seed", "ice", "design", "piers", "peak force raw",
              f"peak {FILTER_S:g} s filtered", "peak window mean",
              "mean force", "peak moment", "peak window impulse (kN s)", "impulse CV",
              "floes passed", "ice passed (m3)", "jammed", "when (s)", "simulated (s)",
              "wall (s)"]
    rows = []
    for p in parts:
        n = numbers[(p.seed, p.condition, p.design)]
        rows.append([str(p.seed), p.condition, p.design, str(n["piers"]),
                     _fmt(n["peak_force_raw_N"], "kN"), _fmt(n["peak_filtered_force_N"], "kN"),
                     _fmt(n["peak_window_mean_force_N"], "kN"),
                     _fmt(n["mean_force_N"], "kN"), _fmt(n["peak_moment_Nm"], "kNm"),
                     _fmt(n["peak_window_impulse_Ns"], "kN"), _fmt(n["impulse_cv"]),
                     str(n["ice_passed_floes"]), _fmt(n["ice_passed_m3"]), _fmt(n["jammed"]),
                     _fmt(n["formed_t_s"]), _fmt(n["simulated_s"]), _fmt(n["wall_s"])])
    d.table(header, rows)

    d.h(2, "AASHTO LRFD 3.9.2.2 crushing force beside the simulated load")
    d.p("F = Ca p t w with Ca = sqrt(5 t / w + 1) (AASHTO LRFD article 3.9.2.2), t the floe "
        f"thickness, w the pier diameter, p = {p_pa / 1e3:.0f} kPa ({p_pa / KSF_PA:.0f} ksf; "
        "AASHTO's value for ice that breaks up at melting temperature and moves in large, "
        "internally sound pieces; give another with --crushing-pressure-pa). This is the force "
        "of ice failing by crushing against the pier. The simulated floes are rigid and never "
        "crush: their load is contact and drag of whole floes, a different mechanism, so the "
        "two are shown side by side and neither checks the other.")
    arows = []
    for p in parts:
        if not p.piers:
            continue
        n = numbers[(p.seed, p.condition, p.design)]
        w = max(q["diameter_m"] for q in p.piers)
        f = aashto_crushing_force_N(p.thickness_m, w, p_pa)
        arows.append([str(p.seed), p.condition, p.design, f"{w:g}", f"{p.thickness_m:g}",
                      _fmt(f, "kN"), _fmt(n["peak_force_raw_N"], "kN"),
                      _fmt(_ratio(n["peak_force_raw_N"], f))])
    d.table(["seed", "ice", "design", "w (m)", "t (m)", "AASHTO crushing F (kN)",
             "simulated raw peak (kN)", "simulated / AASHTO"], arows)

    d.h(2, "Ice at the piers: thickening and the load sources of lodged floes")
    d.p("From the particle frames of each design run (every outputs.particles_interval_s; "
        "docs/buckland.md says how each figure is computed). Near: the mean solid ice per area "
        f"(m, an equivalent thickness) within {_at_piers.NEAR_DIAMETERS:g} pier diameters "
        "upstream of each pier's face; far: the solid ice per covered area of the floes "
        f"{_at_piers.FAR_FIELD_M[0]:g} m to {_at_piers.FAR_FIELD_M[1]:g} m upstream; both "
        "averaged over the (pier, frame) pairs whose far-field band holds ice (their count in "
        "'with ice'); near max: over every pier and frame; thickening: near / far. Lodged: floes at "
        f"least {_at_piers.LARGE_DIAMETER_M:g} m across touching a pier and slower than "
        f"{_at_piers.LODGED_SPEED_MS:g} m/s, with the mean (over their samples) of the "
        "streamwise push of the floes upstream of them, of the water drag on them and of the "
        "structures' reaction (kN). A push several times the drag says the lodged floe passes "
        "on the load of the ice behind it, the seed's explanation of the mixture's larger "
        "loads.")
    prow = []
    for p in parts:
        at = numbers[(p.seed, p.condition, p.design)]["at_piers"]
        if at is None:
            continue
        prow.append([str(p.seed), p.condition, p.design, str(at["frames"]),
                     str(at["pier_frames_with_ice"]),
                     _fmt(at["near_solid_m"]), _fmt(at["near_solid_max_m"]),
                     _fmt(at["far_solid_m"]), _fmt(at["thickening_ratio"]),
                     str(at["lodged_floes"]), str(at["lodged_samples"]),
                     _fmt(at["lodged_largest_m"]), _fmt(at["upstream_push_N"], "kN"),
                     _fmt(at["drag_N"], "kN"), _fmt(at["structure_N"], "kN"),
                     _fmt(at["push_to_drag"])])
    if prow:
        d.table(["seed", "ice", "design", "frames", "with ice", "near (m)", "near max (m)",
                 "far (m)",
                 "thickening", "lodged floes", "samples", "largest (m)", "push from upstream",
                 "drag", "structures", "push / drag"], prow)
    else:
        d.p("Not available: no finished design run with piers wrote particle frames "
            "(outputs.particles_interval_s = 0, or runs shorter than the interval).")

    d.h(2, "The paper's findings")
    d.p("Per design and seed, the mixture against the single layer of 3 m floes: the ratio of "
        "the peak window impulse, of the raw, 0.1 s filtered and window-mean peaks, and of the "
        "coefficient of variation of the per-window impulse (the seed's test: peak-impulse "
        "ratio at least 3, CV ratio at least 1.5).")
    frows = []
    for (seed, cond, design), n in sorted(numbers.items()):
        if cond != "mixture" or n["piers"] == 0:
            continue
        s = numbers.get((seed, "single_layer", design))
        if s is None:
            continue
        filt = (_ratio(n["peak_filtered_force_N"], s["peak_filtered_force_N"])
                if n["peak_filtered_force_N"] is not None
                and s["peak_filtered_force_N"] is not None else None)
        frows.append([str(seed), design,
                      _fmt(_ratio(n["peak_window_impulse_Ns"], s["peak_window_impulse_Ns"])),
                      _fmt(_ratio(n["peak_force_raw_N"], s["peak_force_raw_N"])), _fmt(filt),
                      _fmt(_ratio(n["peak_window_mean_force_N"], s["peak_window_mean_force_N"])),
                      _fmt(_ratio(n["impulse_cv"], s["impulse_cv"]))])
    if frows:
        d.table(["seed", "design", "peak impulse ratio", "raw peak ratio",
                 f"{FILTER_S:g} s filtered peak ratio", "window-mean peak ratio", "CV ratio"],
                frows)
    else:
        d.p("Not available: no design has finished for both the mixture and the single layer.")
    for cond in sorted({p.condition for p in parts}):
        runs = [n for (s, c, dsg), n in numbers.items() if c == cond and n["piers"] > 0]
        jams = [n for n in runs if n["jammed"]]
        d.p(f"{cond}: {len(jams)} of {len(runs)} design runs with piers jammed.")

    if info.get("sensitivity"):
        _sensitivity_section(d, info, numbers, sensitivity_parts(study))

    if figures:
        _plan_figures(study, info, fig_dir, d)

    if figures and parts:
        d.h(2, "Figures")
        by_case: dict[tuple[int, str], list[Part]] = defaultdict(list)
        for p in parts:
            by_case[(p.seed, p.condition)].append(p)
        for (seed, cond), group in sorted(by_case.items()):
            d.h(3, f"{cond}, seed {seed}")
            stage = _stage_figure(group, fig_dir)
            if stage:
                d.img(f"{FIG_DIR}/{stage[0]}", stage[1])
            for p in group:
                for fname, cap in _figures(p, fig_dir):
                    d.img(f"{FIG_DIR}/{fname}", cap)

    d.h(2, "ParaView particle files")
    d.p(_particle_files(study))

    md = study / "report.md"
    hp = study / "report.html"
    runfolder.write_atomic(md, d.markdown())
    runfolder.write_atomic(hp, d.html(study))
    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        return None if isinstance(v, float) and not math.isfinite(v) else v
    runfolder.write_atomic(study / "report.json", json.dumps(
        [{"seed": s, "condition": c, "design": dsg, **{k: clean(v) for k, v in n.items()}}
         for (s, c, dsg), n in sorted(numbers.items())], indent=2) + "\n")
    return md, hp
