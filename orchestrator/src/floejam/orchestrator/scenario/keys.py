"""The scenario key table: every key a scenario file may hold, in one place.

Validation (``validate.py``) and the reference page ``docs/scenarios.md`` (``docs.py``) are both
generated from this table, so a key cannot be accepted without being documented, or documented
without being checked.

Paths are dotted. A ``*`` segment stands for a name the user chooses (``designs.*`` is one table per
bridge design); a ``[]`` suffix marks an array of tables (``ice.populations[]``). A key with
``when=(sibling, values)`` applies only when the sibling key of the same table has one of those
values; given otherwise it is an error, so a scenario never carries a setting that silently does
nothing.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# Sentinels for Key.default.
REQUIRED = object()   # the scenario must give the key
OPTIONAL = object()   # the key may be absent and then has no value at all (not a default)

# Kinds of value. Numbers are finite; "float" accepts TOML integers too.
FLOAT, INT, BOOL, STR, CHOICE, STR_LIST, PAIRS = (
    "float", "int", "bool", "str", "choice", "str_list", "pairs")


@dataclass(frozen=True)
class Key:
    path: str
    kind: str
    doc: str
    unit: str = ""
    default: Any = REQUIRED
    ge: float | None = None   # value >= ge
    gt: float | None = None   # value > gt
    le: float | None = None
    lt: float | None = None
    choices: tuple[str, ...] = ()
    pattern: str | None = None        # regular expression a string (or each list item) must match
    pattern_doc: str = ""             # what the pattern means, in words
    columns: tuple[str, ...] = ()     # PAIRS: the two column names with units
    when: tuple[str, tuple[Any, ...]] | None = None


@dataclass(frozen=True)
class Table:
    """A table (or array of tables, or named tables) with a paragraph for the reference page."""
    path: str
    doc: str
    when: tuple[str, tuple[Any, ...]] | None = None
    min_items: int = 0        # arrays of tables: the least number of entries


_NAME = r"^[A-Za-z][A-Za-z0-9_-]*$"
_NAME_DOC = "a letter, then letters, digits, '_' or '-'"
_ENDPOINT = r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$"
_ENDPOINT_DOC = "a Zenoh endpoint such as 'tcp/127.0.0.1:7447'"
_HYDRO = ("flow.downstream", "kind")

ENTRIES: tuple[Key | Table, ...] = (
    # ------------------------------------------------------------------ scenario
    Table("scenario", "What the scenario is called and what it is for."),
    Key("scenario.name", STR, "Short name, used in run folder names and reports.",
        pattern=_NAME, pattern_doc=_NAME_DOC),
    Key("scenario.description", STR, "One or two sentences on what the scenario represents.",
        default=""),
    Key("scenario.seed", INT, "Seed of every random choice (floe orientations, the mixture's "
        "random placement). Two runs with the same scenario and seed are bitwise identical.",
        default=1, ge=0, le=2**63 - 1),

    # ------------------------------------------------------------------ geometry
    Table("geometry", "The channel both models share (DESIGN section 2): a centerline and cross "
          "sections, either read from CSV files or generated from a few numbers. Stations run "
          "along the centerline from its first point, the upstream end; offsets grow towards "
          "the right bank looking downstream (along the centerline's right-hand normal), as in "
          "both models; elevations are on one arbitrary datum."),
    Key("geometry.kind", CHOICE, "Where the channel comes from.", choices=("generated", "files")),
    Key("geometry.centerline_file", STR, "CSV file with columns `x_m,y_m`, upstream end first; a "
        "relative path is taken from the scenario file's folder (the resolved scenario names it "
        "by absolute path).", when=("kind", ("files",))),
    Key("geometry.sections_file", STR, "CSV file with columns `station_m,offset_m,elevation_m,"
        "manning_n`, one row per point, points of a section in order of offset; a relative path "
        "is taken from the scenario file's folder (the resolved scenario names it by absolute "
        "path).", when=("kind", ("files",))),
    Table("geometry.channel", "A generated trapezoidal channel with floodplains on both sides, "
          "straight or with one circular bend. Its centerline starts at (0, 0) heading along +x, "
          "so in a straight channel x is the station and y is minus the offset.",
          when=("kind", ("generated",))),
    Key("geometry.channel.length_m", FLOAT, "Length of the reach along the centerline.", "m",
        gt=0),
    Key("geometry.channel.section_spacing_m", FLOAT, "Distance between cross sections; the "
        "sections are equally spaced from end to end, round(length / spacing) + 1 of them.",
        "m", default=10.0, gt=0),
    Key("geometry.channel.bed_width_m", FLOAT, "Width of the flat channel bed.", "m", gt=0),
    Key("geometry.channel.bank_slope", FLOAT, "Side slope of the main-channel banks, horizontal "
        "over vertical.", "m/m", default=2.0, ge=0),
    Key("geometry.channel.bankfull_depth_m", FLOAT, "Height of the bank tops above the bed.", "m",
        gt=0),
    Key("geometry.channel.bed_elevation_m", FLOAT, "Bed elevation at the downstream end.", "m"),
    Key("geometry.channel.bed_slope", FLOAT, "Bed slope, drop per length, positive downhill.",
        "m/m", default=0.0002, ge=0, lt=0.1),
    Key("geometry.channel.floodplain_width_m", FLOAT, "Width of each floodplain beyond the bank "
        "tops.", "m", default=50.0, ge=0),
    Key("geometry.channel.floodplain_rise_m", FLOAT, "Height of the valley walls above the bank "
        "tops, so a flood stage raised by ice stays inside the sections.", "m", default=10.0,
        gt=0),
    Key("geometry.channel.manning_n_channel", FLOAT, "Manning's n of the main channel.",
        "s/m^(1/3)", default=0.03, gt=0, le=0.2),
    Key("geometry.channel.manning_n_floodplain", FLOAT, "Manning's n of the floodplains.",
        "s/m^(1/3)", default=0.05, gt=0, le=0.3),
    Key("geometry.channel.bend_angle_deg", FLOAT, "Deflection of the one bend; 0 is a straight "
        "channel, positive turns left.", "deg", default=0.0, ge=-180, le=180),
    Key("geometry.channel.bend_radius_m", FLOAT, "Centerline radius of the bend: at least three "
        "half-widths of the whole section, so a point's projection onto the centerline is unique.",
        "m", default=300.0, gt=0),
    Key("geometry.channel.bend_station_m", FLOAT, "Station where the bend begins.", "m",
        default=0.0, ge=0),

    # ------------------------------------------------------------------ flow
    Table("flow", "Flow boundary conditions and the settings of the 1D unsteady flow model "
          "(DESIGN section 4)."),
    Key("flow.theta", FLOAT, "Weighting of the four-point implicit (Preissmann) scheme; 0.5 is "
        "second order and neutral, larger values damp.", default=0.6, ge=0.5, le=1.0),
    Key("flow.newton_tolerance_m", FLOAT, "Newton iterations of a time step stop when the largest "
        "stage correction is below this.", "m", default=1e-6, gt=0, le=0.01),
    Key("flow.max_newton_iterations", INT, "Newton iterations allowed per step before the step "
        "fails.", default=20, ge=1, le=200),
    Key("flow.time_step_s", FLOAT, "Time step of the flow model; the coupling window must be a "
        "whole number of steps.", "s", default=1.0, gt=0),
    Key("flow.ice_manning_n", FLOAT, "Manning's n of the ice underside, used in the composite "
        "roughness under the accumulation.", "s/m^(1/3)", default=0.02, gt=0, le=0.2),
    Key("flow.momentum_exchange", CHOICE, "How the ice acts on the water: through the ice "
        "roughness of the conveyances (as in the seed) or by returning the drag the DEM computed "
        "on the floes as the ice boundary shear (momentum-consistent).",
        default="conveyance", choices=("conveyance", "dem_drag")),
    Key("flow.ice_displacement", CHOICE, "The water floating ice displaces in the flow model: "
        "its weight over the water density per length (Archimedes; does not follow the floes' "
        "heave, which a hydrostatic 1D model cannot represent and which the DEM's added mass and "
        "radiation damping already carry), or the submerged solid area the DEM measures at the "
        "end of each window (follows the heave and, under explicit coupling, makes it unstable "
        "near the end of the porosity ramp; docs/hydraulics.md).",
        default="weight", choices=("weight", "submerged")),
    Table("flow.upstream", "Upstream boundary condition."),
    Key("flow.upstream.kind", CHOICE, "Kind of upstream condition.",
        default="discharge", choices=("discharge", "discharge_series", "closed")),
    Key("flow.upstream.discharge_m3s", FLOAT, "Constant inflow.", "m3/s", gt=0,
        when=("kind", ("discharge",))),
    Key("flow.upstream.discharge_series", PAIRS, "Inflow hydrograph, linear between points and "
        "constant after the last; times strictly increasing from 0.",
        columns=("time_s", "discharge_m3s"), when=("kind", ("discharge_series",))),
    Table("flow.downstream", "Downstream boundary condition."),
    Key("flow.downstream.kind", CHOICE, "Kind of downstream condition.",
        choices=("stage", "stage_series", "normal_depth", "rating_curve", "closed")),
    Key("flow.downstream.stage_m", FLOAT, "Constant stage (water surface elevation).", "m",
        when=("kind", ("stage",))),
    Key("flow.downstream.stage_series", PAIRS, "Stage hydrograph, linear between points; times "
        "strictly increasing from 0.", columns=("time_s", "stage_m"),
        when=("kind", ("stage_series",))),
    Key("flow.downstream.friction_slope", FLOAT, "Friction slope that sets the normal depth.",
        "m/m", gt=0, lt=0.1, when=("kind", ("normal_depth",))),
    Key("flow.downstream.rating_curve", PAIRS, "Stage-discharge rating, both strictly "
        "increasing.", columns=("stage_m", "discharge_m3s"), when=("kind", ("rating_curve",))),

    # ------------------------------------------------------------------ ice
    Table("ice", "The floes and how they are laid out (DESIGN section 6, ICE_PLACED): a hexagonal "
          "array at a concentration, or a mixture of large floes placed at random without contact "
          "with the gaps filled by layers of small floes. The layout rectangle is moved and "
          "rotated onto the channel and floes outside it or cutting the banks are discarded."),
    Key("ice.layout", CHOICE, "Layout of the floes in the rectangle.",
        choices=("hexagonal", "mixture")),
    Key("ice.concentration", FLOAT, "Plan-area fraction of ice in each layer of the hexagonal "
        "array, or of the large floes of the mixture, measured in the rectangle before clipping "
        "(a hexagonal array cannot exceed close packing, 0.9069).", gt=0, le=0.9069),
    Key("ice.layers", INT, "Hexagonal layout: number of layers; each further layer is dropped on "
        "the ones below and settled.", default=1, ge=1, le=5, when=("layout", ("hexagonal",))),
    Key("ice.fill_layers", INT, "Mixture: layers of small floes that fill the gaps between the "
        "large floes.", default=3, ge=0, le=5, when=("layout", ("mixture",))),
    Key("ice.fill_packing", FLOAT, "Mixture: plan-area packing of each fill layer.", default=0.88,
        gt=0, le=0.9069, when=("layout", ("mixture",))),
    Key("ice.random_orientation", BOOL, "Give each floe a random rotation about its vertical axis "
        "(it matters for tilted and touching floes).", default=True),
    Key("ice.density_kg_m3", FLOAT, "Density of the ice.", "kg/m3", default=917.0, gt=800,
        lt=1000),
    Table("ice.rectangle", "The layout rectangle and where it goes on the channel."),
    Key("ice.rectangle.length_m", FLOAT, "Length of the rectangle along the flow.", "m", gt=0),
    Key("ice.rectangle.width_m", FLOAT, "Width of the rectangle across the flow; floes beyond "
        "the banks are discarded, so it may exceed the channel.", "m", gt=0),
    Key("ice.rectangle.center_station_m", FLOAT, "Station of the rectangle's centre.", "m", ge=0),
    Key("ice.rectangle.center_offset_m", FLOAT, "Lateral offset of the rectangle's centre, "
        "positive towards the right bank.", "m", default=0.0),
    Key("ice.rectangle.rotation_deg", FLOAT, "Rotation of the rectangle from the local "
        "centerline direction, positive anticlockwise.", "deg", default=0.0, ge=-180, le=180),
    Table("ice.populations[]", "Floe populations, one table each. A hexagonal layout has one "
          "population of role `array`; a mixture has one or more of role `large` and one of role "
          "`fill`. A floe is a disk dilated by a sphere: thickness h = 2 R2, diameter "
          "d = 2 (R1 + R2), so the diameter cannot be less than the thickness.", min_items=1),
    Key("ice.populations[].name", STR, "Name of the population in outputs.", pattern=_NAME,
        pattern_doc=_NAME_DOC),
    Key("ice.populations[].role", CHOICE, "Part the population plays in the layout.",
        choices=("array", "large", "fill")),
    Key("ice.populations[].diameter_m", FLOAT, "Floe diameter.", "m", gt=0, le=500),
    Key("ice.populations[].thickness_m", FLOAT, "Floe thickness.", "m", gt=0, le=10),
    Key("ice.populations[].area_share", FLOAT, "Mixture, role `large`: share of the large floes' "
        "plan area that this population holds; the shares sum to 1.", gt=0, le=1,
        when=("role", ("large",))),

    # ------------------------------------------------------------------ contact
    Table("contact", "Contact between floes, and between floes and piers, plates and the bed "
          "(DESIGN section 3)."),
    Key("contact.law", CHOICE, "Contact law from the engine's registry: the seed's (no tension, "
        "Coulomb-limited incremental tangential spring) or one matching LAMMPS "
        "`gran/hooke/history`, kept for the side-by-side benchmark.",
        default="seed", choices=("seed", "lammps_hooke_history")),
    Key("contact.stiffness_modulus_pa", FLOAT, "E_contact: the normal stiffness of a contact is "
        "k_n = E_contact h_min, with h_min the thinner floe's thickness.", "Pa", default=1e7,
        gt=0),
    Key("contact.tangential_stiffness_ratio", FLOAT, "k_t / k_n.", default=0.6, gt=0, le=1.0),
    Key("contact.damping_ratio", FLOAT, "Normal damping as a fraction of critical, set per pair "
        "from the pair's effective mass.", default=0.9, ge=0, le=1.0),
    Key("contact.friction_floe", FLOAT, "Coulomb friction coefficient between floes.",
        default=0.5, ge=0, le=2.0),
    Key("contact.friction_pier", FLOAT, "Coulomb friction coefficient between a floe and a pier "
        "or plate.", default=0.5, ge=0, le=2.0),
    Key("contact.friction_bed", FLOAT, "Coulomb friction coefficient between a floe and the bed "
        "or banks.", default=0.5, ge=0, le=2.0),
    Key("contact.max_time_step_s", FLOAT, "Ask the DEM for a step no larger than this; the "
        "engine's own stable step is used when it is smaller. Absent: the engine's stable step.",
        "s", default=OPTIONAL, gt=0),
    Key("contact.horizontal_fast_path", BOOL, "Use the closed-form distance for two nearly "
        "horizontal floes within the engine's proven tilt bound (GJK otherwise).", default=True),

    # ------------------------------------------------------------------ fluid
    Table("fluid", "Water forces on the floes (DESIGN section 3, seed eq. 5 and 8)."),
    Key("fluid.water_density_kg_m3", FLOAT, "Density of the water.", "kg/m3", default=1000.0,
        gt=900, lt=1100),
    Key("fluid.drag_normal", FLOAT, "Drag coefficient for the relative velocity normal to the "
        "flat faces, on plan area.", default=1.17, ge=0, le=5),
    Key("fluid.drag_tangential", FLOAT, "Drag coefficient for the relative velocity along the "
        "faces, on plan area.", default=0.1, ge=0, le=5),
    Key("fluid.drag_convention", CHOICE, "`standard` is 0.5 rho C A |u| u; `seed_eq5` drops the "
        "0.5 as eq. 5 is printed.", default="standard", choices=("standard", "seed_eq5")),
    Key("fluid.froude_krylov", BOOL, "Add eq. 5's separate pressure term. Under the hydrostatic "
        "1D flow it repeats the buoyancy's downslope part, so it is off by default.",
        default=False),
    Key("fluid.added_mass", BOOL, "Integrate the added mass implicitly (effective mass matrix).",
        default=True),
    Key("fluid.radiation_damping", BOOL, "Linear wave-radiation damping of heave, roll and "
        "pitch.", default=True),
    Key("fluid.vertical_drag", BOOL, "Vertical drag from the water's vertical velocity estimated "
        "from d(stage)/dt (seed spin-up step 6).", default=True),
    Key("fluid.update_interval_s", FLOAT, "Time between evaluations of the fluid loads, in whole "
        "DEM steps (rounded down; capped at 5% of the floes' fastest heave or tilt step). In "
        "between, the loads are held, each evaluation taken at the floe's state predicted to the "
        "middle of the steps it serves, so the error is second order in the interval "
        "(docs/performance.md measures it). 0: every step.", "s", default=0.01, ge=0, le=1.0),

    # ------------------------------------------------------------------ spinup
    Table("spinup", "Criteria and timeouts of the spin-up state machine (DESIGN section 6, seed "
          "section 2.3). Each state ends on its measured criterion; if the criterion is not met "
          "within the state's timeout (simulated time spent in the state) the spin-up fails with "
          "the reason and the last measured values."),
    Key("spinup.procedure", CHOICE, "`staged` is the seed's procedure (section 2.3); `abrupt` "
        "places the ice and releases it at once with its actual porosity reported, the "
        "comparison that shows what the staged procedure is for.", default="staged",
        choices=("staged", "abrupt")),
    Key("spinup.hydro_steady_max_dstage_dt_m_s", FLOAT, "HYDRO_STEADY: after the direct steady "
        "solve, unsteady windows confirm the steady state while max |d stage/dt| over all "
        "sections stays below this.", "m/s", default=1e-5, gt=0),
    Key("spinup.hydro_steady_confirm_windows", INT, "HYDRO_STEADY: consecutive windows that must "
        "meet the bound.", default=3, ge=1, le=1000),
    Key("spinup.hydro_steady_timeout_s", FLOAT, "HYDRO_STEADY timeout.", "s", default=600.0,
        gt=0),
    Key("spinup.ice_placed_max_vertical_speed_m_s", FLOAT, "ICE_PLACED: the layout is done when "
        "the floes placed (and the fill or upper layers dropped) move vertically slower than "
        "this.", "m/s", default=0.01, gt=0),
    Key("spinup.ice_placed_timeout_s", FLOAT, "ICE_PLACED timeout (settling of dropped layers).",
        "s", default=300.0, gt=0),
    Key("spinup.vertical_min_time_s", FLOAT, "VERTICAL: least time the floes equilibrate "
        "vertically with porosity 1.0 reported.", "s", default=30.0, ge=0),
    Key("spinup.vertical_max_vertical_speed_m_s", FLOAT, "VERTICAL: then it ends when the "
        "largest vertical floe speed is below this.", "m/s", default=0.005, gt=0),
    Key("spinup.vertical_timeout_s", FLOAT, "VERTICAL timeout.", "s", default=600.0, gt=0),
    Key("spinup.porosity_ramp_s", FLOAT, "POROSITY_RAMP: time over which the reported porosity "
        "falls from 1.0 to the measured porosity.", "s", default=300.0, gt=0),
    Key("spinup.porosity_ramp_shape", CHOICE, "POROSITY_RAMP: `linear` lowers the reported "
        "porosity at a constant rate; `cosine` (0.5 - 0.5 cos(pi t / T) of the way) starts and "
        "ends with no rate, which leaves a long reach less of the long-wave oscillation SETTLED "
        "waits out.", default="linear", choices=("linear", "cosine")),
    Key("spinup.settled_max_dstage_dt_m_s", FLOAT, "SETTLED: the flow counts as steady again "
        "when max |d stage/dt| is below this.", "m/s", default=1e-4, gt=0),
    Key("spinup.settled_max_vertical_speed_m_s", FLOAT, "SETTLED: and the floes have stopped "
        "moving vertically when their largest vertical speed is below this.", "m/s",
        default=0.002, gt=0),
    Key("spinup.settled_confirm_windows", INT, "SETTLED: consecutive windows that must meet both "
        "bounds.", default=3, ge=1, le=1000),
    Key("spinup.settled_timeout_s", FLOAT, "SETTLED timeout.", "s", default=1200.0, gt=0),
    Key("spinup.release_distance_m", FLOAT, "RELEASED: the checkpoint is written when the leading "
        "edge of the ice is this close (along the centerline) to the structure line.", "m",
        default=50.0, ge=0),
    Key("spinup.structure_station_m", FLOAT, "Station of the structure line the leading edge is "
        "measured to. Absent: the most upstream pier or plate of any design.", "m",
        default=OPTIONAL, ge=0),
    Key("spinup.released_timeout_s", FLOAT, "RELEASED timeout: the ice must reach the release "
        "distance within this time.", "s", default=1800.0, gt=0),

    # ------------------------------------------------------------------ designs
    Table("designs", "Bridge designs, one table per design named by its key "
          "(`[designs.two_piers]`). Each design runs from the spin-up checkpoint with its piers "
          "and plates added. The name `baseline` is reserved for the run without structures."),
    Table("designs.*", "One bridge design: a named set of piers and plates."),
    Key("designs.*.description", STR, "What the design is.", default=""),
    Table("designs.*.piers[]", "Piers: vertical cylinders from the bed to above the highest "
          "stage."),
    Key("designs.*.piers[].x_m", FLOAT, "x of the pier axis.", "m"),
    Key("designs.*.piers[].y_m", FLOAT, "y of the pier axis.", "m"),
    Key("designs.*.piers[].diameter_m", FLOAT, "Pier diameter.", "m", gt=0, le=50),
    Table("designs.*.plates[]", "Booms or gates: fixed vertical plates from the bed to above the "
          "water, either between two plan points or across the channel at a station."),
    Key("designs.*.plates[].kind", CHOICE, "`points`: between (x1, y1) and (x2, y2); `across`: "
        "at a station, between two offsets or from bank to bank.", default="points",
        choices=("points", "across")),
    Key("designs.*.plates[].x1_m", FLOAT, "x of the first end.", "m", when=("kind", ("points",))),
    Key("designs.*.plates[].y1_m", FLOAT, "y of the first end.", "m", when=("kind", ("points",))),
    Key("designs.*.plates[].x2_m", FLOAT, "x of the second end.", "m",
        when=("kind", ("points",))),
    Key("designs.*.plates[].y2_m", FLOAT, "y of the second end.", "m",
        when=("kind", ("points",))),
    Key("designs.*.plates[].station_m", FLOAT, "Station of the plate.", "m", ge=0,
        when=("kind", ("across",))),
    Key("designs.*.plates[].offset_left_m", FLOAT, "Offset of the plate's left end. Absent: "
        "the section's left end.", "m", default=OPTIONAL, when=("kind", ("across",))),
    Key("designs.*.plates[].offset_right_m", FLOAT, "Offset of the plate's right end. Absent: "
        "the section's right end.", "m", default=OPTIONAL, when=("kind", ("across",))),

    # ------------------------------------------------------------------ coupling
    Table("coupling", "Lockstep coupling of the two models (DESIGN section 5)."),
    Key("coupling.window_s", FLOAT, "Length of a coupling window.", "s", default=1.0, gt=0),
    Key("coupling.scheme", CHOICE, "`jacobi`: both models advance a window at once; "
        "`gauss_seidel`: the DEM first, then the flow model with the DEM's fresh outputs.",
        default="jacobi", choices=("jacobi", "gauss_seidel")),
    Key("coupling.implicit", BOOL, "Repeat each window from snapshots until the interface data "
        "converge.", default=False),
    Key("coupling.max_iterations", INT, "Implicit coupling: most iterations of one window; a "
        "window that has not converged by then stops the run.", default=10, ge=1, le=100,
        when=("implicit", (True,))),
    Key("coupling.relaxation", FLOAT, "Implicit coupling: under-relaxation factor of the "
        "interface data (1 is none).", default=0.5, gt=0, le=1,
        when=("implicit", (True,))),
    Key("coupling.residual_tolerance", FLOAT, "Implicit coupling: converged when the relative "
        "change of every interface field between iterations is below this (relative to the "
        "largest of the output, the input and the window's first input).", default=1e-4, gt=0,
        lt=1, when=("implicit", (True,))),
    Key("coupling.ack_timeout_s", FLOAT, "Wall-clock time to wait for a node's ack of a window "
        "before the run stops naming the node and window.", "s", default=60.0, gt=0),
    Key("coupling.control_timeout_s", FLOAT, "Wall-clock time to wait for a node's reply to "
        "configure, snapshot, restore or shutdown (configuring the DEM lays out the floes).",
        "s", default=300.0, gt=0),
    Key("coupling.startup_timeout_s", FLOAT, "Wall-clock time to wait at the start for both "
        "nodes' liveliness tokens. A node whose token goes later is dead at once; how fast that "
        "is noticed is Zenoh's lease.", "s", default=60.0, gt=0),

    # ------------------------------------------------------------------ run
    Table("run", "What to run after the spin-up."),
    Key("run.duration_s", FLOAT, "Simulated time of each design run, from the checkpoint.", "s",
        gt=0),
    Key("run.designs", STR_LIST, "Designs to run, by name; empty: every design in the file.",
        default=[], pattern=_NAME, pattern_doc=_NAME_DOC),
    Key("run.include_baseline", BOOL, "Also run the no-structure baseline.", default=True),
    Key("run.dem_threads", INT, "OpenMP threads of the DEM engine; 0: OpenMP's default, "
        "OMP_NUM_THREADS if it is set, else one per core (results do not depend on it).",
        default=0, ge=0, le=1024),

    # ------------------------------------------------------------------ outputs
    Table("outputs", "What a run writes into its folder besides the resolved scenario, the "
          "manifest, the per-window pier loads and the summary, which are always written."),
    Key("outputs.section_interval_s", FLOAT, "Interval of the per-section ice statistics and flow "
        "state; a whole number of coupling windows.", "s", default=10.0, gt=0),
    Key("outputs.pier_series_interval_s", FLOAT, "Interval of the DEM's full-rate pier load "
        "series, DESIGN/pier_series.csv (the DEM step ending nearest each multiple; every step "
        "when shorter than the step).", "s", default=0.01, gt=0),
    Key("outputs.particles_interval_s", FLOAT, "Interval of the ParaView particle frames, a whole "
        "number of coupling windows: every floe's state and the loads on it, PART/particles.pvd "
        "and PART/particles/frame_WINDOW.vtp for the spin-up and each design; 0 writes none.",
        "s", default=0.0, ge=0),
    Key("outputs.plots", BOOL, "Draw the figures (layout, loads, stage profiles) at the end.",
        default=True),

    # ------------------------------------------------------------------ zenoh
    Table("zenoh", "Where the processes meet. Everything binds to loopback unless endpoints here "
          "or on the command line say otherwise."),
    Key("zenoh.mode", CHOICE, "Zenoh session mode.", default="peer", choices=("peer", "client")),
    Key("zenoh.listen", STR_LIST, "Endpoints to listen on.", default=["tcp/127.0.0.1:0"],
        pattern=_ENDPOINT, pattern_doc=_ENDPOINT_DOC),
    Key("zenoh.connect", STR_LIST, "Endpoints to connect to (nodes started elsewhere, or a "
        "router).", default=[], pattern=_ENDPOINT, pattern_doc=_ENDPOINT_DOC),
)

KEYS: dict[str, Key] = {e.path: e for e in ENTRIES if isinstance(e, Key)}
TABLES: dict[str, Table] = {e.path: e for e in ENTRIES if isinstance(e, Table)}


@dataclass
class Node:
    """A table in the tree the validator walks."""
    path: str
    spec: Table | None
    keys: dict[str, Key] = field(default_factory=dict)
    tables: dict[str, "Node"] = field(default_factory=dict)   # name -> child ("x" or "x[]")
    wildcard: "Node | None" = None                             # the "*" child of named tables


def build_tree() -> Node:
    root = Node("", None)
    nodes: dict[str, Node] = {"": root}
    for entry in ENTRIES:
        parent_path, _, name = entry.path.rpartition(".")
        parent = nodes[parent_path]
        if isinstance(entry, Table):
            node = Node(entry.path, entry)
            nodes[entry.path] = node
            if name == "*":
                parent.wildcard = node
            else:
                parent.tables[name] = node
        else:
            parent.keys[name] = entry
    return root
