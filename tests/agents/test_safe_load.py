"""Loading a policy to act unpickles nothing from its file: a crafted ``model.zip`` whose
pickled fields would run code loads without running it (or is refused)."""

from __future__ import annotations

import base64
import contextlib
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from rcdpr_agents.learned import LearnedPolicy, PolicyLoadError, custom_objects

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "policies" / "balance_mappo"


class _Touch:
    """Unpickling this creates ``path``: a stand-in for any code a crafted file runs."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.path,))


def _crafted(run_dir: Path, marker: Path, field: str) -> None:
    """Copy the shipped run into ``run_dir`` with ``field`` of its model replaced by a
    pickle that touches ``marker``."""
    shutil.copytree(SHIPPED, run_dir)
    model = run_dir / "model.zip"
    with zipfile.ZipFile(SHIPPED / "model.zip") as source:
        members = {name: source.read(name) for name in source.namelist()}
    data = json.loads(members["data"])
    blob = base64.b64encode(pickle.dumps(_Touch(marker))).decode()
    data[field] = {":type:": "<class 'x'>", ":serialized:": blob}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(model, "w") as target:
        for name, content in members.items():
            target.writestr(name, content)


@pytest.mark.parametrize("field", ["policy_class", "lr_schedule", "_last_obs"])
def test_pickled_fields_of_a_known_kind_are_never_unpickled(tmp_path: Path, field: str) -> None:
    marker = tmp_path / "ran"
    _crafted(tmp_path / "run", marker, field)
    policy = LearnedPolicy.load(tmp_path / "run")
    assert not marker.exists()
    # ... and it acts exactly as the shipped policy loaded the plain way.
    plain = PPO.load(SHIPPED / "model.zip", custom_objects=custom_objects("mappo"))
    obs = np.random.default_rng(0).uniform(-1, 1, (4, *plain.observation_space.shape))
    np.testing.assert_array_equal(
        policy.model.predict(obs.astype(np.float32), deterministic=True)[0],
        plain.predict(obs.astype(np.float32), deterministic=True)[0],
    )
    # The file is hostile: stable-baselines3's own load runs its payload.
    others = {} if field == "policy_class" else custom_objects("mappo")
    with contextlib.suppress(Exception):  # the payload's return value is no valid field
        PPO.load(tmp_path / "run" / "model.zip", custom_objects=others)
    assert marker.exists()


def test_an_unknown_pickled_field_is_refused(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    _crafted(tmp_path / "run", marker, "surprise")
    with pytest.raises(PolicyLoadError, match=r"pickled fields .*\['surprise'\]"):
        LearnedPolicy.load(tmp_path / "run")
    assert not marker.exists()
