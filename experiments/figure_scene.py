"""Figure of one synthetic twin: an RGB frame, its depth, its instance mask and a top view with the cuboids.

``python experiments/figure_scene.py [--scene miniroom_1] [--frame 20] [--out experiments/figures/miniroom_1.png]``
renders the frame with the Kinect-like noise on and writes a PNG (the README shows it).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from semmap.config import compose_config  # noqa: E402
from semmap.sources.synthetic.generate import RenderJob, build_job_scene  # noqa: E402
from semmap.sources.synthetic.render import Renderer  # noqa: E402
from semmap.sources.synthetic.scene import KIND_CLUTTER, KIND_OBJECT, KIND_SUPPORT  # noqa: E402

log = logging.getLogger("figure_scene")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="miniroom_1")
    parser.add_argument("--path", default="active")
    parser.add_argument("--frame", type=int, default=72)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    job = compose_config("render", [f"scene={args.scene}", f"path={args.path}"], RenderJob)
    scene, path = build_job_scene(job)
    frame = Renderer(scene).frame(args.frame, path.camera_poses[args.frame], job.sensor, job.seed)

    fig = plt.figure(figsize=(16, 4.2))
    axes = [fig.add_subplot(1, 4, i + 1) for i in range(4)]
    axes[0].imshow(frame.rgb)
    axes[0].set_title(f"{args.scene}, frame {args.frame}: RGB")
    im = axes[1].imshow(np.where(frame.depth > 0, frame.depth, np.nan), cmap="viridis")
    axes[1].set_title("depth (m), Kinect-like noise; white = missing")
    fig.colorbar(im, ax=axes[1], fraction=0.035)
    ids = frame.instance_ids.astype(float)
    ids[ids == 0] = np.nan
    axes[2].imshow(np.mod(ids * 37, 101), cmap="tab20", interpolation="nearest")
    labelled = [i for i in np.unique(frame.instance_ids) if i and scene.objects[i - 1].kind == KIND_OBJECT]
    axes[2].set_title(f"instances ({len(labelled)} labelled objects in view)")
    for ax in axes[:3]:
        ax.set_axis_off()

    top = axes[3]
    top.add_patch(Rectangle(scene.room_min, *(scene.room_max - scene.room_min), fill=False, color="k", lw=1.5))
    style = {KIND_OBJECT: ("tab:red", 1.2), KIND_SUPPORT: ("tab:blue", 0.8), KIND_CLUTTER: ("tab:gray", 0.8)}
    for o in scene.objects:
        color, lw = style[o.kind]
        top.add_patch(Rectangle(o.centroid[:2] - o.extent[:2] / 2, *o.extent[:2], fill=False, color=color, lw=lw))
        if o.kind == KIND_OBJECT:
            top.annotate(o.class_name, o.centroid[:2], fontsize=6, ha="center", color=color)
    top.plot(path.base[:, 0], path.base[:, 1], "-", color="tab:green", lw=1, label="active path")
    cam = path.camera_poses[args.frame]
    top.arrow(cam[0, 3], cam[1, 3], 0.5 * cam[0, 2], 0.5 * cam[1, 2], width=0.03, color="k")
    top.plot([], [], color="tab:red", label="GT cuboids")
    top.plot([], [], color="tab:blue", label="unlabelled supports")
    top.plot([], [], color="tab:gray", label="unlabelled clutter")
    top.set_aspect("equal")
    top.legend(fontsize=6, loc="upper right")
    top.set_title("top view (m)")
    fig.tight_layout()
    out = args.out or Path(__file__).parent / "figures" / f"{args.scene}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
