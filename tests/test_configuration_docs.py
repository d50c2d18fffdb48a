"""The configuration reference covers every field of ``semmap run`` and every knob name shared across stages."""

from __future__ import annotations

from pathlib import Path

from semmap.config import compose_config, documented_fields, field_comments
from semmap.pipeline import PipelineConfig
from semmap.reports import config_reference

ROOT = Path(__file__).resolve().parents[1]


def _fields():
    return documented_fields(compose_config("config", [], PipelineConfig))


def test_every_field_of_semmap_run_has_its_comment():
    missing = [doc.key for doc in _fields() if not doc.doc]
    assert not missing, f"fields without a #: comment: {missing}"


def test_every_knob_name_shared_by_two_groups_is_in_the_glossary():
    groups: dict[str, set[str]] = {}
    for doc in _fields():
        groups.setdefault(doc.key.rsplit(".", 1)[-1], set()).add(doc.key.split(".")[0])
    glossary = (ROOT / "docs" / "configuration.md").read_text().split("## Names that recur across stages")[1]
    glossary = glossary.split("\n## ")[0]
    shared = sorted(name for name, where in groups.items() if len(where) > 1)
    assert shared and all(f"`{name}`" in glossary for name in shared), shared


def test_a_comment_covers_the_fields_right_below_it_up_to_a_blank_line():
    from dataclasses import dataclass

    @dataclass
    class Example:
        #: Image size, pixels.
        width: int = 1
        height: int = 2

        depth: float = 0.0
        #: Its own.
        seed: int = 0

    assert field_comments(Example) == {"width": "Image size, pixels.", "height": "Image size, pixels.",
                                       "seed": "Its own."}


def test_the_reference_shows_the_composed_value_not_the_schema_default():
    reference = config_reference("config")
    assert "| `registration.method` | `\"online\"` |" in reference    # conf/config.yaml's choice
    assert "| `registration.clouds.max_depth` | `4.0` |" in reference   # set by conf/registration/online.yaml
