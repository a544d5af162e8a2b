"""The decomposition file format's own API (issue 23): LandmarkSection, open_decomposition, and the
deprecated aliases that keep the old saved-build import paths working.

The format itself (round trips, digests, sizes, malformed files) is tested in test_build_file.py.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from skyroute import InvalidInputError, Planner, decompose, synthetic_city
from skyroute.build import SavedBuild, landmark_section, load_build, save_build
from skyroute.decomposition.decomposition_file import (
    LandmarkSection,
    load_decomposition,
    open_decomposition,
    save_decomposition,
)


@pytest.fixture(scope="module")
def scene():
    field = synthetic_city(size_m=200.0, n_buildings=6, seed=4).replace(extent=(0.0, 0.0, 200.0, 200.0))
    dec = decompose(field, min_cell_m=8.0)
    return dec, Planner(dec, risk_weight=6.0, landmarks=3).landmarks


def _section(lm, **kw) -> LandmarkSection:
    values = {"levels": lm.levels, "leaves": lm.leaves, "step_m": lm.step_m, "fingerprint": lm.fingerprint,
              "risk_weight": 6.0}  # fmt: skip
    values.update(kw)
    return LandmarkSection(**values)


def test_a_landmark_section_round_trips_through_the_file(scene, tmp_path):
    dec, lm = scene
    section = landmark_section(dec, lm, 6.0)
    assert section is not None and section.count == 3 and section.n_leaves == len(dec)
    save_decomposition(tmp_path / "d.skyroute", dec, attachments={"a": "x"}, landmarks=section)
    got = open_decomposition(tmp_path / "d.skyroute")
    assert got.attachments == {"a": "x"} and len(got.decomposition) == len(dec)
    assert got.landmarks is not None and got.landmarks.risk_weight == 6.0
    assert got.landmarks.fingerprint == lm.fingerprint
    np.testing.assert_array_equal(got.landmarks.levels, lm.levels)
    np.testing.assert_array_equal(got.landmarks.leaves, lm.leaves)
    for arr in (got.landmarks.leaves, got.landmarks.step_m, got.landmarks.levels):
        assert not arr.flags.writeable
    bare = tmp_path / "bare.skyroute"
    save_decomposition(bare, dec)
    assert open_decomposition(bare).landmarks is None
    assert load_decomposition(bare)[1] == {}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"levels": np.zeros((5, 3), dtype=np.int16)}, "uint16"),
        ({"levels": np.zeros((5, 65), dtype=np.uint16)}, "1 <= K <= 64"),
        ({"leaves": np.arange(2)}, "one value per landmark"),
        ({"fingerprint": "abc"}, "64 hex digits"),
        ({"risk_weight": -1.0}, "risk_weight must be a finite number >= 0"),
        ({"risk_weight": float("nan")}, "risk_weight"),
    ],
)
def test_a_landmark_section_validates_itself(scene, change, match):
    _, lm = scene
    if "levels" in change and change["levels"].shape[1] == 65:
        change = {**change, "leaves": np.arange(65), "step_m": np.ones(65)}
    with pytest.raises(InvalidInputError, match=match):
        _section(lm, **change)


def test_the_format_layer_takes_sections_not_planner_landmarks(scene, tmp_path):
    dec, lm = scene
    with pytest.raises(InvalidInputError, match="LandmarkSection or None, got Landmarks"):
        save_decomposition(tmp_path / "d.skyroute", dec, landmarks=lm)  # type: ignore[arg-type]
    other = decompose(synthetic_city(size_m=200.0, n_buildings=3, seed=9), min_cell_m=8.0)
    with pytest.raises(InvalidInputError, match="must cover the decomposition's"):
        save_decomposition(tmp_path / "d.skyroute", other, landmarks=_section(lm))
    assert not (tmp_path / "d.skyroute").exists()


def test_landmark_section_checks_the_cost_fingerprint(scene):
    dec, lm = scene
    assert landmark_section(dec, None, None) is None
    with pytest.raises(InvalidInputError, match="cost fingerprint differs"):
        landmark_section(dec, lm, 25.0)
    with pytest.raises(InvalidInputError, match="landmarks=, which is None"):
        landmark_section(dec, None, 6.0)


def test_the_old_import_paths_still_work_and_warn(scene, tmp_path):
    dec, lm = scene
    import skyroute.decomposition as decomposition
    from skyroute.decomposition import build_file

    for old, new in (
        (decomposition, "SavedBuild"),
        (build_file, "SavedBuild"),
        (build_file, "load_build"),
        (build_file, "save_build"),
        (build_file, "load_decomposition"),
    ):
        with pytest.warns(DeprecationWarning, match=f"import {new} from skyroute|{new} is deprecated"):
            value = getattr(old, new)
        assert (
            value
            is {
                "SavedBuild": SavedBuild,
                "load_build": load_build,
                "save_build": save_build,
                "load_decomposition": load_decomposition,
            }[new]
        )
    with pytest.raises(AttributeError):
        decomposition.no_such_name  # noqa: B018
    with pytest.warns(DeprecationWarning, match="save_decomposition"):
        old_save = build_file.save_decomposition
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        old_save(tmp_path / "old.skyroute", dec, landmarks=lm, landmarks_risk_weight=6.0)  # the old signature
        with pytest.raises(InvalidInputError, match="cost fingerprint differs"):  # and its old check
            old_save(tmp_path / "bad.skyroute", dec, landmarks=lm, landmarks_risk_weight=25.0)
    got = open_decomposition(tmp_path / "old.skyroute").landmarks
    assert got is not None and got.risk_weight == 6.0
    np.testing.assert_array_equal(got.levels, lm.levels)
