"""The registry of scene kinds: every kind opens through it, and an unknown one is an error naming the others."""

from __future__ import annotations

import pytest

from semmap.errors import InputError
from semmap.pipeline import PipelineConfig
from semmap.sources import SCENE_KINDS, SOURCES, open_source
from semmap.sources.spec import SceneSpec


def test_an_unknown_scene_kind_lists_the_known_ones_when_opened_and_when_configured():
    assert SCENE_KINDS == tuple(SOURCES) == ("twin", "random", "tum", "sequence")
    with pytest.raises(InputError, match="unknown scene kind 'holodeck'; known: twin, random, tum, sequence") as err:
        open_source(SceneSpec(kind="holodeck"))
    assert err.value.field == "scene.kind"
    with pytest.raises(InputError, match="known: twin, random, tum, sequence"):
        PipelineConfig(scene=SceneSpec(kind="holodeck"))


def test_the_bundled_tum_cabinet_opens_through_the_registry_with_its_boxes():
    source = open_source(SceneSpec(name="tum_fr3_cabinet", kind="tum"), max_frames=2)
    assert source.n_frames == 2 and source.ground_truth is None
    assert source.frame(0).boxes_2d is not None
