"""The compose files under docker/ against the Compose Specification schema, and what they promise.

Every compose file, alone and merged with its override, must validate against the schema kept
beside the repository (`../shared/compose-spec/compose-spec.json`, draft-07). The loopback
override must keep every container on the host network with endpoints on 127.0.0.0/8 only, and
the base file must reach the nodes by service name. A table of broken documents shows that the
validator rejects what it should.
"""
from __future__ import annotations

import copy
import ipaddress
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

if os.environ.get("CI"):
    # In CI a missing test dependency is a failure, not a skip.
    import jsonschema
    import yaml
else:
    jsonschema = pytest.importorskip("jsonschema")
    yaml = pytest.importorskip("yaml")

REPO = Path(__file__).resolve().parents[1]
DOCKER = REPO / "docker"
# The shared folder beside the checkout, or wherever $FLOEJAM_SHARED_DIR says (a clone made
# elsewhere, e.g. in /tmp, has no ../shared).
SHARED = Path(os.environ.get("FLOEJAM_SHARED_DIR", REPO.parent / "shared"))
SCHEMA_PATH = SHARED / "compose-spec" / "compose-spec.json"
BASE = DOCKER / "compose.yaml"
LOOPBACK = DOCKER / "compose.loopback.yaml"
COMPOSE_FILES = sorted(p for p in DOCKER.iterdir() if p.suffix in (".yaml", ".yml"))
IMAGES = ("dem", "hydraulics", "orchestrator")


@pytest.fixture(scope="module")
def validator():
    if not SCHEMA_PATH.is_file():
        pytest.fail(f"Compose Specification schema not found at {SCHEMA_PATH} "
                    "(set FLOEJAM_SHARED_DIR to the shared folder)")
    schema = json.loads(SCHEMA_PATH.read_text())
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


def load(path: Path) -> dict:
    with path.open() as fh:
        doc = yaml.safe_load(fh)
    assert isinstance(doc, dict), f"{path} is not a YAML mapping"
    return doc


def errors_of(validator, doc) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path)) or '<root>'}: {e.message}"
            for e in sorted(validator.iter_errors(doc), key=lambda e: list(map(str, e.path)))]


# Compose merge rules (Compose Specification, "Merge and override"), for the keys our files use:
# mappings merge key by key, `command` and `entrypoint` are replaced, service volumes are merged
# by their target path, other sequences are appended without repeats.
REPLACED = {"command", "entrypoint"}


def _volume_target(entry) -> str:
    if isinstance(entry, dict):
        return entry["target"]
    parts = entry.split(":")
    return parts[1] if len(parts) > 1 else parts[0]


def merge(base, override, key: str | None = None):
    if isinstance(base, dict) and isinstance(override, dict):
        out = dict(base)
        for k, v in override.items():
            out[k] = merge(base[k], v, k) if k in base else copy.deepcopy(v)
        return out
    if isinstance(base, list) and isinstance(override, list) and key not in REPLACED:
        if key == "volumes":
            by_target = {_volume_target(v): v for v in base}
            by_target.update({_volume_target(v): v for v in override})
            return list(by_target.values())
        return base + [v for v in override if v not in base]
    return copy.deepcopy(override)


_VAR = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(?::?-([^}]*))?\}")


def interpolate(value):
    """Substitute ${NAME:-default} with its default, as compose does with NAME unset."""
    if isinstance(value, str):
        return _VAR.sub(lambda m: m.group(2) or "", value)
    if isinstance(value, list):
        return [interpolate(v) for v in value]
    if isinstance(value, dict):
        return {k: interpolate(v) for k, v in value.items()}
    return value


def endpoints(service: dict) -> list[tuple[str, str]]:
    """(option, host) for every --listen/--connect endpoint in a service's command."""
    cmd = service.get("command", [])
    assert isinstance(cmd, list), "commands are written in exec form"
    found = []
    for opt, value in zip(cmd, cmd[1:]):
        if opt in ("--listen", "--connect"):
            m = re.fullmatch(r"tcp/(\[[^\]]+\]|[^:/]+):(\d+)", value)
            assert m, f"endpoint {value!r} is not tcp/HOST:PORT"
            found.append((opt, m.group(1).strip("[]")))
    return found


def test_compose_files_found():
    assert BASE in COMPOSE_FILES and LOOPBACK in COMPOSE_FILES


@pytest.mark.parametrize("path", COMPOSE_FILES, ids=lambda p: p.name)
def test_compose_file_matches_schema(validator, path):
    assert errors_of(validator, load(path)) == []


def test_merged_loopback_matches_schema(validator):
    merged = merge(load(BASE), load(LOOPBACK))
    assert errors_of(validator, merged) == []


BROKEN = [
    ({"services": {"dem": {"image": "floejam/dem", "comand": ["node", "dem"]}}},
     "services/dem: 'comand' does not match any of the regexes: '^x-'"),
    ({"services": {"dem": {"image": "floejam/dem"}}, "servces": {}},
     "<root>: 'servces' does not match any of the regexes: '^x-'"),
    ({"services": {"dem": {"image": "floejam/dem", "network_mode": 7}}},
     "services/dem/network_mode: 7 is not of type 'string'"),
    ({"services": {"dem": {"image": "floejam/dem", "restart": ["no"]}}},
     "['no'] is not of type 'string'"),
    ({"services": {"dem": {"image": "floejam/dem", "depends_on": "hydraulics"}}},
     "services/dem/depends_on: 'hydraulics' is not valid under any of the given schemas"),
    ({"services": ["dem", "hydraulics"]}, "['dem', 'hydraulics'] is not of type 'object'"),
]


@pytest.mark.parametrize("doc, message", BROKEN, ids=[m for _, m in BROKEN])
def test_validator_rejects_broken_documents(validator, doc, message):
    errors = errors_of(validator, doc)
    assert any(message in e for e in errors), errors


def test_a_broken_copy_of_our_compose_file_is_rejected(validator):
    doc = load(BASE)
    doc["services"]["dem"]["volumes"] = "runs:/runs"
    assert errors_of(validator, doc) != []


def test_base_reaches_nodes_by_service_name():
    doc = interpolate(load(BASE))
    services = doc["services"]
    assert set(IMAGES) <= set(services)
    for name, service in services.items():
        assert "network_mode" not in service, f"{name}: the base file uses the project network"
        for opt, host in endpoints(service):
            if opt == "--listen":
                assert host == "0.0.0.0", f"{name} listens on {host}"
            else:
                assert host in services, f"{name} connects to {host}, which is not a service"
    orchestrator = services["orchestrator"]
    assert {host for _, host in endpoints(orchestrator)} == {"dem", "hydraulics"}
    assert any(str(v).endswith(":/runs") for v in orchestrator["volumes"])
    assert "runs" in doc["volumes"]


def test_every_service_joins_the_same_run():
    merged = interpolate(merge(load(BASE), load(LOOPBACK)))
    run_ids = {name: service.get("environment", {}).get("FLOEJAM_RUN_ID")
               for name, service in merged["services"].items()}
    assert len(set(run_ids.values())) == 1 and None not in run_ids.values(), run_ids


def test_loopback_override_stays_on_loopback():
    merged = interpolate(merge(load(BASE), load(LOOPBACK)))
    for name, service in merged["services"].items():
        assert service.get("network_mode") == "host", f"{name} is not on the host network"
        assert "networks" not in service and "ports" not in service, name
        assert endpoints(service), f"{name} has no explicit endpoint"
        for opt, host in endpoints(service):
            assert ipaddress.ip_address(host).is_loopback, f"{name}: {opt} {host}"
        assert service["environment"]["ZENOH_CONFIG"], name


def test_loopback_zenoh_config_disables_multicast_scouting():
    text = (DOCKER / "zenoh" / "loopback.json5").read_text()
    body = re.sub(r"//[^\n]*", "", text)
    assert re.search(r"multicast\s*:\s*\{\s*enabled\s*:\s*false", body), body


@pytest.mark.parametrize("image", IMAGES)
def test_images_are_built_from_the_repository_with_the_install_script(image):
    services = load(BASE)["services"]
    build = services[image]["build"]
    context = (DOCKER / build["context"]).resolve()
    assert context == REPO
    dockerfile = context / build["dockerfile"]
    text = dockerfile.read_text()
    assert "ARG BASE_IMAGE=python:3.12-slim" in text
    assert re.search(r"scripts/install\.sh --venv /opt/floejam [a-z ]*\b" + image.split("_")[0], text) \
        or image == "orchestrator"
    assert "--editable" not in text
    assert 'ENTRYPOINT ["floejam"]' in text
    assert Path(f"{dockerfile}.dockerignore").is_file()


def test_hydraulics_image_installs_no_compiler():
    text = (DOCKER / "hydraulics.Dockerfile").read_text()
    assert not re.search(r"\b(g\+\+|gcc|clang|build-essential|cmake)\b", text)


def _complete_run(folder: Path) -> None:
    """A run folder with every file the checker asks for, laid out as `floejam run` writes it
    (the real layout is checked on a real run in tests/test_integration_run.py)."""
    (folder / "scenario.toml").write_text("[run]\nduration_s = 2.0\n")
    (folder / "manifest.json").write_text(json.dumps({
        "status": "complete", "designs": ["baseline", "two_piers"],
        "nodes": {"dem": {}, "hydraulics": {}}}))
    verdict = {"jam": {"jammed": False, "formed_t_s": None}}
    (folder / "summary.json").write_text(json.dumps({"designs": {"baseline": verdict,
                                                                 "two_piers": verdict}}))
    (folder / "coupling.csv").write_text("part,window\nspinup,0\nspinup,1\nbaseline,2\n"
                                         "two_piers,2\n")
    for part in ("spinup", "baseline", "two_piers"):
        (folder / part).mkdir()
        (folder / part / "sections.csv").write_text("window,section\n1,0\n")
        (folder / part / "dem_metrics.csv").write_text("window,floes\n1,36\n")
    (folder / "baseline" / "pier_loads.csv").write_text("window,pier\n")
    (folder / "two_piers" / "pier_loads.csv").write_text("window,pier\n2,0\n")
    (folder / "checkpoint").mkdir()
    (folder / "checkpoint" / "spinup.ckpt").write_bytes(b"\x00" * 8)


def _checker(folder: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(DOCKER / "check_run_folder.py"), str(folder)],
                          capture_output=True, text=True)


def test_run_folder_checker_accepts_a_complete_run(tmp_path):
    _complete_run(tmp_path)
    r = _checker(tmp_path)
    assert r.returncode == 0, r.stderr


def test_run_folder_checker_allows_files_it_does_not_know(tmp_path):
    _complete_run(tmp_path)
    (tmp_path / "two_piers" / "particles_0001.vtp").write_text("")
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "dem.log").write_text("ready\n")
    r = _checker(tmp_path)
    assert r.returncode == 0, r.stderr


def _resumed(d: Path) -> None:
    """A run resumed from a checkpoint has no spin-up part."""
    manifest = json.loads((d / "manifest.json").read_text())
    manifest["resumed_from"] = {"checkpoint": "spun/checkpoint/spinup.ckpt"}
    (d / "manifest.json").write_text(json.dumps(manifest))
    (d / "coupling.csv").write_text("part,window\nbaseline,2\ntwo_piers,2\n")
    for name in ("sections.csv", "dem_metrics.csv"):
        (d / "spinup" / name).unlink()
    (d / "spinup").rmdir()


def test_run_folder_checker_accepts_a_resumed_run(tmp_path):
    _complete_run(tmp_path)
    _resumed(tmp_path)
    r = _checker(tmp_path)
    assert r.returncode == 0, r.stderr


def _connected(d: Path) -> None:
    """A run that drove nodes started elsewhere, as the compose services do, lists no nodes."""
    manifest = json.loads((d / "manifest.json").read_text())
    manifest["nodes"] = None
    manifest["command"] = ["floejam", "run", "s.toml", "--connect", "tcp/127.0.0.1:7447"]
    (d / "manifest.json").write_text(json.dumps(manifest))


def test_run_folder_checker_accepts_a_run_with_nodes_started_elsewhere(tmp_path):
    _complete_run(tmp_path)
    _connected(tmp_path)
    r = _checker(tmp_path)
    assert r.returncode == 0, r.stderr


def _no_nodes_without_connect(d: Path) -> None:
    _connected(d)
    manifest = json.loads((d / "manifest.json").read_text())
    manifest["command"] = ["floejam", "run", "s.toml"]
    (d / "manifest.json").write_text(json.dumps(manifest))


def _drop_node(d: Path) -> None:
    manifest = json.loads((d / "manifest.json").read_text())
    del manifest["nodes"]["dem"]
    (d / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize("spoil, message", [
    (lambda d: None, "no such run folder"),
    (lambda d: (d / "summary.json").unlink(), "summary.json: missing"),
    (lambda d: (d / "RUNNING").write_text(""), "RUNNING: the run is not complete"),
    (lambda d: (d / "FAILED").write_text("dem died"), "the run is not complete dem died"),
    (lambda d: (d / "manifest.json").write_text('{"status": "failed", "designs": ["baseline"], '
                                                '"nodes": {"dem": {}, "hydraulics": {}}}'),
     "status 'failed', expected 'complete'"),
    (lambda d: (d / "manifest.json").write_text('[1, 2]'), "manifest.json: not a JSON object"),
    (lambda d: (d / "summary.json").write_text('{"designs": {"baseline": {"jam": {"jammed": '
                                                'false}}}}'),
     "no result for two_piers"),
    (lambda d: (d / "summary.json").write_text('{"designs": {"baseline": {}, "two_piers": '
                                                '{"jam": {"jammed": true}}}}'),
     "design baseline has no jam verdict"),
    (lambda d: (d / ".pier_loads.csv.partial").write_text(""), "unfinished output left behind"),
    (lambda d: (d / "scenario.toml").write_text("[run\n"), "scenario.toml: not valid TOML"),
    (_drop_node, "no entry for the node(s) dem under 'nodes'"),
    (_no_nodes_without_connect, "no 'nodes', and the run did not --connect"),
    (lambda d: (d / "coupling.csv").write_text("part,window\nspinup,0\nbaseline,1\n"),
     "parts ['spinup', 'baseline'], expected ['spinup', 'baseline', 'two_piers']"),
    (lambda d: (d / "two_piers" / "sections.csv").unlink(), "two_piers/sections.csv: missing"),
    (lambda d: (d / "spinup" / "dem_metrics.csv").write_text("window,floes\n"),
     "spinup/dem_metrics.csv: a header and no rows"),
    (lambda d: (d / "baseline" / "pier_loads.csv").write_text(""),
     "baseline/pier_loads.csv: empty (no header)"),
    (lambda d: (d / "checkpoint" / "spinup.ckpt").write_bytes(b""),
     "spinup.ckpt: missing or empty"),
    (lambda d: (_resumed(d), (d / "coupling.csv").write_text(
        "part,window\nspinup,0\nbaseline,2\ntwo_piers,2\n")),
     "parts ['spinup', 'baseline', 'two_piers'], expected ['baseline', 'two_piers']"),
], ids=["no folder", "no summary", "running", "failed", "manifest status", "manifest not object",
        "design missing", "no jam verdict", "partial series", "bad toml", "node missing", "no nodes, no --connect", "part missing in log",
        "series missing", "series without rows", "pier loads empty", "empty checkpoint",
        "resumed run with spin-up windows"])
def test_run_folder_checker_rejects(tmp_path, spoil, message):
    folder = tmp_path / "run"
    if message != "no such run folder":
        folder.mkdir()
        _complete_run(folder)
    spoil(folder)
    r = _checker(folder)
    assert r.returncode == 1 and message in r.stderr, r.stderr
