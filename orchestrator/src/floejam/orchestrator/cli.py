"""The ``floejam`` command: one command, subcommands per job."""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path

from . import scenario as _scenario
from . import verify as _verify

COMPONENTS = ("floejam-protocol", "floejam-hydraulics", "floejam-dem", "floejam-orchestrator")
NODE_ENTRY_POINTS = "floejam.nodes"
RUN_ID_ENV = "FLOEJAM_RUN_ID"


class NodeError(Exception):
    """``floejam node`` cannot start the node; the message says why and what is installed."""


def installed_nodes() -> dict[str, metadata.EntryPoint]:
    """The nodes installed components register (entry point group ``floejam.nodes``), by name."""
    return {ep.name: ep for ep in sorted(metadata.entry_points(group=NODE_ENTRY_POINTS),
                                         key=lambda e: e.name)}


def component_versions() -> dict[str, str | None]:
    """Installed version of each floejam component (None where it is not installed)."""
    out: dict[str, str | None] = {}
    for dist in COMPONENTS:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _version_text() -> str:
    parts = [f"floejam {metadata.version('floejam-orchestrator')}"]
    for dist, ver in component_versions().items():
        if dist != "floejam-orchestrator":
            parts.append(f"  {dist}: {ver or 'not installed'}")
    parts.append(f"  python {platform.python_version()} ({sys.executable})")
    return "\n".join(parts)


class _VersionAction(argparse.Action):
    """Print the versions as written (argparse's own action re-wraps the lines)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the versions of floejam and its installed components, then exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version_text())
        parser.exit(0)


def _cmd_verify(args: argparse.Namespace) -> int:
    suites = _verify.discover_suites()
    if args.list:
        if not suites:
            raise _verify.VerifyError("no verification suites are installed")
        for name, suite in suites.items():
            print(f"{name} ({suite.distribution}): {len(suite.cases)} cases")
            for cid in suite.cases:
                print(f"  {cid}")
        return 0
    pairs = _verify.select(suites, args.part, args.case or ())
    figure_dir = None
    if args.report is not None:
        figure_dir = args.report.parent / f"{args.report.stem}_figures"
        figure_dir.mkdir(parents=True, exist_ok=True)
    results = []
    t0 = time.perf_counter()
    for i, (suite, cid) in enumerate(pairs, 1):
        print(f"[{i}/{len(pairs)}] {cid} ...", end="", file=sys.stderr, flush=True)
        r = _verify.run_case(suite, cid, figure_dir=figure_dir, full=args.full)
        why = f"  ({r['exception']})" if r.get("exception") else ""
        print(f" {'ok' if r['passed'] else 'FAILED'} in {r['wall_s']:.1f} s{why}",
              file=sys.stderr, flush=True)
        results.append(r)
    failed = [r["id"] for r in results if not r["passed"]]
    if args.json:
        json.dump(results, sys.stdout, indent=2)
        sys.stdout.write("\n")
    if args.report is not None:
        header = {"date (UTC)": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
                  "command": "floejam verify " + " ".join(sys.argv[2:]),
                  "versions": ", ".join(f"{d} {v}" for d, v in component_versions().items() if v),
                  "full": str(args.full)}
        text = _verify.markdown_report(results, suites, figure_dir.name if figure_dir else None,
                                       header)
        _verify.write_atomically(args.report, text)
        print(f"report written to {args.report}", file=sys.stderr)
    print(f"{len(results) - len(failed)} passed, {len(failed)} failed "
          f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
    return 1 if failed else 0


def _cmd_validate(args: argparse.Namespace) -> int:
    try:
        scen = _scenario.load(args.scenario)
    except _scenario.ScenarioError as exc:
        print(exc, file=sys.stderr)
        return 1
    if args.quiet:
        print(f"{args.scenario}: valid; runs: {', '.join(scen.design_names())}", file=sys.stderr)
    else:
        sys.stdout.write(f"# {args.scenario} resolved: every default filled in\n")
        sys.stdout.write(scen.to_toml())
    return 0


def _cmd_node(args: argparse.Namespace) -> int:
    # The protocol is imported here, not at the top, so the other subcommands work without it.
    from floejam.protocol import ProtocolError, validate_run_id
    from floejam.protocol.session import settings_from_args

    nodes = installed_nodes()
    if args.name not in nodes:
        have = ", ".join(nodes) or "none (install floejam-hydraulics or floejam-dem)"
        raise NodeError(f"no node {args.name!r} is installed; installed nodes: {have}")
    run_id = args.run_id or os.environ.get(RUN_ID_ENV)
    if not run_id:
        raise NodeError(f"give the run to join with --run-id ID (or ${RUN_ID_ENV}); it must be "
                        "the orchestrator's run id")
    try:
        validate_run_id(run_id)
        settings = settings_from_args(args)
    except ProtocolError as exc:
        raise NodeError(str(exc)) from None
    ep = nodes[args.name]
    try:
        serve = ep.load()
    except ImportError as exc:
        raise NodeError(f"node {args.name!r} ({ep.value}) cannot be loaded: {exc}") from None
    try:
        return int(serve(settings, run_id))
    except ProtocolError as exc:    # e.g. a Zenoh setting the session refuses
        raise NodeError(str(exc)) from None


def _cmd_run(args: argparse.Namespace) -> int:
    from . import launch
    return launch.run_command(args, spinup_only=False)


def _cmd_spinup(args: argparse.Namespace) -> int:
    from . import launch
    return launch.run_command(args, spinup_only=True)


def _cmd_study(args: argparse.Namespace) -> int:
    from . import study
    return study.run_study(args)


_STUDY_EXIT_TEXT = """exit status:
  0    every part finished and the report is written
  1    a part failed (the others ran; the report holds what finished), or no report
  2    refused before anything started (no scenarios in DIR, a bad scenario or option, an
       --out that holds another study)
  130  interrupted by Ctrl-C or SIGTERM: the running part is marked FAILED; run the same
       command again to go on"""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} threads: expected 1 or more")
    return value


_EXIT_TEXT = """exit status:
  0    the run finished: every part ran, summary.json is written
  1    the run started and failed (a node died or reported an error, an invalid message, an
       ack timeout, a spin-up criterion timed out); the folder holds FAILED with the reason
  2    refused before anything started (bad scenario or option, the output folder exists, an
       unusable checkpoint, a node not installed)
  3    a node did not come up within coupling.startup_timeout_s; the folder holds FAILED
  130  interrupted by Ctrl-C or SIGTERM: the nodes are stopped, the folder holds FAILED"""


def _add_run_arguments(p: argparse.ArgumentParser, spinup: bool) -> None:
    p.add_argument("scenario", type=Path, metavar="SCENARIO", help="the scenario TOML file")
    p.add_argument("--out", type=Path, metavar="DIR", required=spinup, default=None,
                   help="the run folder; it must not exist or be empty"
                        + ("" if spinup else " (default: runs/NAME-<UTC time>)"))
    if not spinup:
        p.add_argument("--design", action="append", metavar="NAME",
                       help="run this design after the spin-up (repeatable; 'baseline' is the "
                            "run without structures); default: the scenario's run.designs and "
                            "run.include_baseline")
        p.add_argument("--from", dest="from_checkpoint", type=Path, metavar="CHECKPOINT",
                       help="skip the spin-up: start the designs from this spin-up checkpoint "
                            "(RUNFOLDER/checkpoint/spinup.ckpt of a run or of floejam spinup of "
                            "the same scenario)")
    p.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help="drive nodes that run elsewhere, meeting them at this Zenoh endpoint "
                        "(repeatable); no node is started. Default: start both nodes here, on "
                        "a free loopback port")
    p.add_argument("--run-id", metavar="ID", default=None,
                   help=f"the run id (the nodes join with it); default ${RUN_ID_ENV}, else "
                        "NAME-<UTC time>-<pid>")
    p.add_argument("--threads", type=_positive_int, metavar="N", default=None,
                   help="OpenMP threads of the DEM engine (sets run.dem_threads)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="floejam",
        description="River-ice simulation: a DEM of ice floes coupled to 1D unsteady river flow.")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    v = sub.add_parser(
        "verify", help="run the verification suites of the installed components",
        description="Run the verification cases that installed components register: each case "
                    "compares a measured quantity with a reference we did not make up, within a "
                    "stated tolerance. Exit status 0 when every case passes.")
    v.add_argument("part", nargs="?", help="one suite (e.g. hydraulics, dem); default: all")
    v.add_argument("--case", action="append", metavar="ID",
                   help="run only this case id (repeatable)")
    v.add_argument("--json", action="store_true", help="print the results as a JSON list")
    v.add_argument("--report", type=Path, metavar="FILE",
                   help="write a Markdown report (figures go to FILE's stem + _figures/)")
    v.add_argument("--full", action="store_true",
                   help="the larger versions of the cases (more seeds, finer grids)")
    v.add_argument("--list", action="store_true", help="list the installed suites and cases")
    v.set_defaults(func=_cmd_verify)

    val = sub.add_parser(
        "validate", help="check a scenario file and print it with every default filled in",
        description="Check a scenario file against the scenario key table (docs/scenarios.md) "
                    "and the checks between keys. A valid file is printed resolved, every default "
                    "filled in; otherwise every problem is listed with the key, the value and what "
                    "was expected, and the exit status is 1.")
    val.add_argument("scenario", type=Path, metavar="SCENARIO", help="the scenario TOML file")
    val.add_argument("-q", "--quiet", action="store_true",
                     help="print one line instead of the resolved scenario")
    val.set_defaults(func=_cmd_validate)

    r = sub.add_parser(
        "run", help="run a scenario: the spin-up, its checkpoint, then each design",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EXIT_TEXT,
        description="Run a scenario end to end: validate it, start the DEM and hydraulics nodes "
                    "(or meet nodes elsewhere with --connect), spin up (DESIGN section 6), write "
                    "the checkpoint, then run each design from it. Progress goes to stderr; the "
                    "results go to the run folder (docs/orchestrator.md). Ctrl-C stops the nodes "
                    "and marks the folder FAILED.")
    _add_run_arguments(r, spinup=False)
    r.set_defaults(func=_cmd_run)

    su = sub.add_parser(
        "spinup", help="run only the spin-up of a scenario and write its checkpoint",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EXIT_TEXT,
        description="Run the spin-up of a scenario up to its checkpoint (DIR/checkpoint/"
                    "spinup.ckpt) and stop; `floejam run SCENARIO --from DIR/checkpoint/"
                    "spinup.ckpt` then runs designs from it.")
    _add_run_arguments(su, spinup=True)
    su.set_defaults(func=_cmd_spinup)

    st = sub.add_parser(
        "study", help="run a study: one spin-up per ice condition and seed, every design from it, "
                      "then the report",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_STUDY_EXIT_TEXT,
        description="Run every scenario of a study folder (single_layer.toml, double_layer.toml, "
                    "mixture.toml; with --reduced those of DIR/reduced): for each layout seed "
                    "one spin-up per ice condition and every design, the no-pier baseline "
                    "included, from that spin-up's checkpoint; then write report.md and "
                    "report.html in the study folder (docs/buckland.md). Running the same "
                    "command again skips every part whose run folder is complete.")
    st.add_argument("directory", type=Path, metavar="DIR", help="the study folder, e.g. "
                    "scenarios/buckland")
    st.add_argument("--reduced", action="store_true",
                    help="the reduced scenarios of DIR/reduced (shorter ice reach)")
    st.add_argument("--seeds", type=_positive_int, default=1, metavar="N",
                    help="layout seeds 1..N (scenario.seed), one spin-up each (default 1)")
    st.add_argument("--out", type=Path, metavar="OUT", default=None,
                    help="the study folder to write or resume (default runs/study-<DIR name>"
                         "[-reduced])")
    st.add_argument("--threads", type=_positive_int, metavar="N", default=None,
                    help="OpenMP threads of the DEM engine (sets run.dem_threads)")
    st.add_argument("--crushing-pressure-pa", type=float, default=None, metavar="P",
                    help="effective ice crushing strength p of the AASHTO LRFD 3.9.2.2 force "
                         "in the report (default: see docs/buckland.md)")
    st.add_argument("--report-only", action="store_true",
                    help="run nothing: write the report of the parts already finished")
    st.add_argument("--sensitivity", action="store_true",
                    help="also run seed 1 of every condition and design under each sensitivity "
                         "variant (contact stiffness x4 and /4, the other drag convention, the "
                         "tangential drag coefficient from the ice roughness, the other "
                         "momentum exchange) and compare them in the report")
    st.add_argument("--conditions", nargs="+", metavar="NAME", default=None,
                    help="run only these ice conditions (e.g. mixture)")
    st.add_argument("--designs", nargs="+", metavar="NAME", default=None,
                    help="run only these designs (e.g. baseline bridge_1)")
    st.set_defaults(func=_cmd_study)

    nd = sub.add_parser(
        "node", help="run one model node (dem or hydraulics) until the orchestrator shuts it down",
        description="Run a model node: a process hosting one model that speaks the floejam "
                    "protocol over Zenoh. Nodes are found through the entry points of group "
                    f"{NODE_ENTRY_POINTS!r}, so an installation holds only the nodes of the "
                    "components it has. The node joins the run given by --run-id, declares its "
                    "liveliness token and serves configure, snapshot, restore and shutdown "
                    "queries and step commands until a shutdown query (exit status 0), SIGTERM "
                    "or Ctrl-C.")
    nd.add_argument("name", metavar="NAME", help="the node to run, e.g. hydraulics or dem")
    nd.add_argument("--run-id", metavar="ID", default=None,
                    help=f"the run to join (its keys are floejam/ID/...); default ${RUN_ID_ENV}")
    try:
        from floejam.protocol.session import add_zenoh_arguments
    except ImportError:
        pass          # without the protocol, `floejam node` explains itself when it is run
    else:
        add_zenoh_arguments(nd)
    nd.set_defaults(func=_cmd_node)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.func(args)
    except (_verify.VerifyError, NodeError) as exc:
        print(f"floejam {args.command}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"floejam {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
