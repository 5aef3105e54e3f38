"""The house's layers and its single sources of truth, checked.

- `dexforce_core` imports nothing of the web, and `server` nothing of the studio page
  (each checked in a fresh interpreter that imports every module of the package);
- each closed name set is defined once (`dexforce_core.kinds`) and everything that offers
  a choice offers exactly that set;
- task modules share code through `tasks.kit` / `tasks.rolling`, never one another.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dexforce_core import kinds
from dexforce_core.learn.features import OBS_PARTS

REPO = Path(__file__).resolve().parents[2]

_IMPORT_ALL = """
import importlib, json, pkgutil, sys
pkg = importlib.import_module({package!r})
for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
    importlib.import_module(info.name)
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {forbidden!r})))
"""


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        (
            "dexforce_core",
            ["fastapi", "starlette", "uvicorn", "viser", "mjviser", "server", "studio_ui"],
        ),
        ("server", ["viser", "mjviser", "studio_ui"]),
    ],
)
def test_a_layer_imports_nothing_from_the_layers_above(package, forbidden):
    code = _IMPORT_ALL.format(package=package, forbidden=set(forbidden))
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=240
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_every_observation_variant_has_its_parts():
    assert tuple(OBS_PARTS) == kinds.OBSERVATIONS


def test_the_train_job_and_the_cli_offer_exactly_the_kinds():
    from dexforce_core.cli import build_parser
    from server.job_kinds import ReplayParams, TrainParams

    schema = TrainParams.model_json_schema()
    props = schema["properties"]
    enums = {
        k: tuple(props[k].get("enum") or schema["$defs"][props[k]["$ref"].split("/")[-1]]["enum"])
        for k in ("observation", "action", "size")
    }
    assert enums == {
        "observation": kinds.OBSERVATIONS,
        "action": kinds.ACTIONS,
        "size": kinds.MODEL_SIZES,
    }
    targets = ReplayParams.model_json_schema()["properties"]["targets"]
    assert tuple(targets["enum"]) == kinds.TARGET_KINDS
    sub = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    train = {a.dest: a.choices for a in sub["train"]._actions if a.choices}
    assert train["observation"] == kinds.OBSERVATIONS and train["size"] == kinds.MODEL_SIZES
    replay = {a.dest: a.choices for a in sub["replay"]._actions if a.choices}
    assert replay["targets"] == kinds.TARGET_KINDS


def test_task_modules_do_not_import_one_another():
    from dexforce_core.tasks.registry import BUILTIN

    tasks = set(BUILTIN)
    for module in BUILTIN:
        path = REPO / (module.replace(".", "/") + ".py")
        tree = ast.parse(path.read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert not (imported & tasks), f"{module} imports {sorted(imported & tasks)}"


def test_recording_defaults_are_the_simulations():
    from dexforce_core.constants import K_P_DEFAULT, K_V_DEFAULT
    from dexforce_core.control import ImpedanceCfg
    from dexforce_core.hand import HandCfg
    from dexforce_core.recording import RecordingMeta

    meta = RecordingMeta(task="t", seed=0, stage="replay", fingers=("ff",))
    assert meta.timestep == HandCfg().timestep == 1 / 480
    assert (meta.k_p, meta.k_v) == (ImpedanceCfg().k_p, ImpedanceCfg().k_v)
    assert (meta.k_p, meta.k_v) == (K_P_DEFAULT, K_V_DEFAULT)
