"""Which scene a job runs on: a synthetic twin, a random room, a TUM RGB-D sequence or a sequence folder.

The kinds are registered with the functions that open them in ``semmap.sources.SOURCES``, which checks
``kind``; ``SceneSpec`` checks only what each kind needs of its fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from semmap.sources.synthetic.random_scene import ChangePairConfig, RandomRoomConfig
from semmap.sources.synthetic.scene import SceneConfig

#: The scene whose ``tum`` frames are the bundled keyframes when it names no ``root``.
BUNDLED_TUM = "tum_fr3_cabinet"


@dataclass(frozen=True)
class SceneSpec:
    """Which scene a job runs on (one of ``semmap.sources.SCENE_KINDS``); each kind reads only its own fields."""

    #: Short name used in folder names (``miniroom_1``, ``random_7``).
    name: str = "miniroom_1"
    #: ``twin`` (lay out a bundled ground truth), ``random`` (a random room by ``layout_seed``), ``tum`` (a TUM
    #: RGB-D sequence at ``root``; the scene ``tum_fr3_cabinet`` with no root reads the bundled keyframes) or
    #: ``sequence`` (a semmap sequence folder at ``root``).
    kind: str = "twin"
    #: For twins: the BenchBot environment ``name:variant``.
    environment: str = "miniroom:1"
    #: For random rooms: the layout seed.
    layout_seed: int = 0
    #: For random rooms: 0 is the room as drawn; 1 and 2 are the first and the second visit of a change pair drawn
    #: from it (``pair``: objects removed, added and moved between the visits), for scene change detection.
    visit: int = 0
    #: For ``tum`` and ``sequence``: the folder.
    root: str = ""
    dressing: SceneConfig = field(default_factory=SceneConfig)
    random_room: RandomRoomConfig = field(default_factory=RandomRoomConfig)
    pair: ChangePairConfig = field(default_factory=ChangePairConfig)

    def __post_init__(self) -> None:
        if self.visit not in (0, 1, 2):
            raise ValueError(f"scene.visit must be 0 (a random room as drawn), 1 or 2 (a change pair's visits), got "
                             f"{self.visit!r}")
        if self.visit and self.kind != "random":
            raise ValueError(f"scene.visit={self.visit} is for random rooms only (scene.kind=random), not "
                             f"{self.kind!r}")
        if self.kind == "sequence" and not self.root:
            raise ValueError("scene.kind=sequence needs scene.root (the sequence folder)")
        if self.kind == "tum" and not self.root and self.name != BUNDLED_TUM:
            raise ValueError(f"scene.kind=tum needs scene.root (a TUM RGB-D sequence folder); only "
                             f"scene={BUNDLED_TUM} reads the bundled keyframes")
