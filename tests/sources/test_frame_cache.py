"""The rendered-frame cache: a second open renders nothing, a changed key reads nothing stale, and it is bounded."""

from __future__ import annotations

import os

import numpy as np
import pytest

from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic import cache as frame_cache
from semmap.sources.synthetic.cache import FrameCacheConfig, prune
from semmap.sources.synthetic.paths import PathConfig
from semmap.sources.synthetic.render import Renderer, SensorConfig

SMALL = SensorConfig(width=80, height=60, fx=65.6, fy=65.6, cx=39.5, cy=29.5)


def frames(config, seed=0, n=3):
    source = open_source(SceneSpec(), PathConfig(max_frames=n), SMALL, seed=seed, cache=config)
    out = [source.frame(i) for i in range(source.n_frames)]
    if config is not None:
        source.frame.cache.flush()   # the background writes, finished
    return out


def assert_same(a, b):
    for x, y in zip(a, b):
        assert x.index == y.index and x.timestamp == y.timestamp and x.intrinsics == y.intrinsics
        for name in ("rgb", "depth", "pose_gt", "pose_odom", "instance_ids", "class_ids"):
            np.testing.assert_array_equal(getattr(x, name), getattr(y, name))
            assert getattr(x, name).dtype == getattr(y, name).dtype


def test_a_second_open_reads_every_frame_from_the_cache_and_renders_none(tmp_path, monkeypatch):
    config = FrameCacheConfig(dir=str(tmp_path))
    first = frames(config)
    assert_same(first, frames(None))   # cached frames are the frames

    def no_render(*args, **kwargs):
        raise AssertionError("rendered a cached frame")

    monkeypatch.setattr(Renderer, "frame", no_render)
    monkeypatch.setattr(Renderer, "__init__", no_render)
    assert_same(first, frames(config))


def test_frames_rendered_ahead_by_workers_are_those_rendered_in_process_and_are_cached(tmp_path, monkeypatch):
    config = FrameCacheConfig(dir=str(tmp_path), render_workers=2)
    source = open_source(SceneSpec(), PathConfig(max_frames=24), SMALL, cache=config)
    assert source.frame.ahead is not None

    def no_render(*args, **kwargs):
        raise AssertionError("a frame rendered ahead was rendered by the run")

    with monkeypatch.context() as patch:   # the run's own renderer: the workers are other processes
        patch.setattr(Renderer, "frame", no_render)
        ahead = [source.frame(i) for i in range(source.n_frames)]
    assert_same(ahead, frames(None, n=24))
    monkeypatch.setattr(Renderer, "frame", no_render)
    assert_same(ahead, frames(config, n=24))   # the workers stored every frame


def test_a_frame_asked_out_of_turn_or_a_stopped_worker_leaves_the_rest_to_the_run(tmp_path, caplog):
    expected = frames(None, n=24)
    for case in ("out of turn", "worker stopped"):
        config = FrameCacheConfig(dir=str(tmp_path / case.replace(" ", "_")), render_workers=2)
        source = open_source(SceneSpec(), PathConfig(max_frames=24), SMALL, cache=config)
        order = list(range(24))
        if case == "out of turn":
            order = [5, *range(5), *range(6, 24)]
        else:
            source.frame(0)
            source.frame.ahead._workers[1].kill()
            order = order[1:]
        with caplog.at_level("INFO", logger="semmap.sources.ahead"):
            got = {i: source.frame(i) for i in order}
        assert case in caplog.text
        assert_same([got[i] for i in order], [expected[i] for i in order])


def test_a_changed_seed_or_renderer_code_reads_no_stale_frames(tmp_path, monkeypatch):
    config = FrameCacheConfig(dir=str(tmp_path))
    frames(config, seed=0)
    other = frames(config, seed=1)
    assert not np.array_equal(other[0].depth, frames(None, seed=0)[0].depth)
    assert len(list(tmp_path.iterdir())) == 2
    monkeypatch.setattr(frame_cache, "code_digest", lambda: "another renderer")
    frames(config, seed=0)
    assert len(list(tmp_path.iterdir())) == 3


def test_a_corrupt_cached_frame_is_rendered_again(tmp_path):
    config = FrameCacheConfig(dir=str(tmp_path))
    first = frames(config)
    (entry,) = tmp_path.iterdir()
    (entry / "000001.npz").write_bytes(b"not a frame")
    assert_same(first, frames(config))
    assert not list(entry.glob(".*.tmp*"))   # no temporary file is left behind


def test_the_cache_drops_its_least_recently_used_entries_past_its_bound(tmp_path):
    for i, name in enumerate(("old", "newer", "current")):
        entry = tmp_path / name
        entry.mkdir()
        (entry / "000000.npz").write_bytes(b"x" * 1000)
        os.utime(entry, (1000 + i, 1000 + i))
    removed = prune(tmp_path, 2500, keep=tmp_path / "current")
    assert removed == [tmp_path / "old"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["current", "newer"]


def test_a_bad_bound_names_its_field():
    with pytest.raises(ValueError, match="frame_cache.max_gb"):
        FrameCacheConfig(max_gb=0)


def test_the_renderer_version_ignores_comments_and_docstrings_but_not_code(tmp_path):
    from semmap.sources.synthetic.cache import source_digest

    module = tmp_path / "m.py"

    def digest(text):
        module.write_text(text)
        return source_digest([module], tmp_path)

    base = digest('"""A module."""\n\ndef f(x):\n    """Doubles."""\n    return 2 * x\n')
    assert digest('"""Reworded."""\n\n\ndef f(x):  # a comment\n    """Twice x."""\n    return 2 * x\n') == base
    assert digest('"""A module."""\n\ndef f(x):\n    """Doubles."""\n    return 3 * x\n') != base
    (tmp_path / "sub").mkdir()
    module = tmp_path / "sub" / "m.py"
    assert digest('"""A module."""\n\ndef f(x):\n    """Doubles."""\n    return 2 * x\n') != base   # named by its path
