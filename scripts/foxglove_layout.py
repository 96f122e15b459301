"""The Foxglove layout for dishbot session files, and its picture.

    .venv/bin/python -m scripts.foxglove_layout                   # writes docs/foxglove/dishbot-layout.json
    .venv/bin/python -m scripts.foxglove_layout --picture SESSION.mcap   # and docs/foxglove/layout.png

The layout is built with foxglove-sdk's own layout types (`foxglove.layouts`, generated from
Foxglove's layout schema, https://docs.foxglove.dev/docs/visualization/layouts), so the file
is Foxglove's documented format: a 3D panel on `/scene` + `/tf` (the table, the dishwasher,
the cups and the arm moving, in the `world` frame), the image panel on `/camera` (the
annotated perception image after each step), and a plot of `/belief`: P(dirty) of the
robot's objects obj1..obj4 on the session's simulated time line. Foxglove: Layouts -> Import
from file, then open the session file.

The picture is not a Foxglove screenshot (there is no Foxglove app on the machine that made
it): it is the layout's three panels drawn with matplotlib from one real session file's
data - the bodies' frames of `/tf` (from above, arm links joined) with the `/scene` boxes'
footprints, the last `/camera` image, and the `/belief` series the plot shows.
"""

from __future__ import annotations

import argparse
import base64
import io
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "docs" / "foxglove" / "dishbot-layout.json"
PICTURE = ROOT / "docs" / "foxglove" / "layout.png"
PLOTTED_IDS = ("obj1", "obj2", "obj3", "obj4")
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728")


def layout():
    import foxglove.layouts as fl

    three_d = fl.ThreeDeePanel(
        title="3D: /scene + /tf",
        config=fl.ThreeDeeConfig(
            follow_tf="world",
            fixed_frame="world",
            follow_mode="follow-none",
            camera_state=fl.ThreeDeeCameraState(distance=2.2, perspective=True, phi=55.0, theta_offset=-40.0,
                                                target_offset=(0.45, -0.1, 0.0)),
            topics={"/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        ),
    )
    image = fl.ImagePanel(
        title="camera: /camera",
        config=fl.ImageConfig(image_mode=fl.ImageModeConfig(image_topic="/camera")),
    )
    plot = fl.PlotPanel(
        title="belief: P(dirty)",
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f'/belief.objects[:]{{id=="{oid}"}}.p_dirty', label=f"{oid} P(dirty)",
                                 color=color, enabled=True, timestamp_method="receiveTime")
                   for oid, color in zip(PLOTTED_IDS, COLORS)],
            min_y_value=0.0, max_y_value=1.0, show_legend=True, legend_display="floating",
            x_axis_val="timestamp",
        ),
    )
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=1, content=image),
            fl.SplitItem(proportion=1, content=plot),
        ])),
    ]))


def layout_text() -> str:
    """The layout file's text (indented JSON of foxglove-sdk's serialisation)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + "\n"


def _session_data(path: Path):
    """(body frames at the last /tf, /scene boxes, the last /camera PNG, the /belief series)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    tf, scene, camera, belief = None, None, None, []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=["/tf", "/scene"]):
            if channel.topic == "/tf":
                tf = {t.child_frame_id: (t.translation.x, t.translation.y, t.translation.z) for t in decoded.transforms}
            else:
                scene = decoded
        f.seek(0)
        for schema, channel, message in make_reader(f).iter_messages(topics=["/camera", "/belief"]):
            value = json.loads(message.data)
            if channel.topic == "/camera":
                camera = base64.b64decode(value["data"])
            else:
                belief.append((message.log_time / 1e9, {o["id"]: o["p_dirty"] for o in value["objects"]}))
    return tf, scene, camera, belief


def picture(session: Path, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    tf, scene, camera, belief = _session_data(session)
    fig = plt.figure(figsize=(12, 6.2), dpi=100)
    grid = fig.add_gridspec(2, 2, width_ratios=(3, 2))
    ax3 = fig.add_subplot(grid[:, 0])
    ax3.set_title("3D: /scene + /tf (drawn from above, at the last sample)", fontsize=10)
    for entity in getattr(scene, "entities", []) or []:
        origin = (tf or {}).get(entity.frame_id)
        if origin is None:
            continue
        for cube in entity.cubes:
            x, y = origin[0] + cube.pose.position.x, origin[1] + cube.pose.position.y
            ax3.add_patch(plt.Rectangle((x - cube.size.x / 2, y - cube.size.y / 2), cube.size.x, cube.size.y,
                                        fill=True, alpha=0.25, color=(cube.color.r, cube.color.g, cube.color.b)))
    import re

    chain = sorted((k for k in (tf or {}) if re.search(r"/link_\d+$", k)), key=lambda k: int(k.rsplit("_", 1)[1]))
    hand = [k for k in (tf or {}) if k.split("/")[0] == (chain[0].split("/")[0] if chain else None) and k not in chain]
    for name, (x, y, z) in (tf or {}).items():
        if name in chain or name in hand:
            continue
        ax3.plot(x, y, "o", color="#444", ms=4)
        ax3.annotate(name.split("/")[0], (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    if chain:
        ax3.plot([tf[k][0] for k in chain], [tf[k][1] for k in chain], "-o", color="#8a2be2", ms=3, lw=1.2,
                 label="arm: link_1..link_6")
        ax3.plot([tf[k][0] for k in hand], [tf[k][1] for k in hand], ".", color="#8a2be2", ms=3, label="arm: hand, fingers")
        ax3.legend(loc="lower right", fontsize=8)
    ax3.set_aspect("equal")
    ax3.set_xlabel("x (m), frame world")
    ax3.set_ylabel("y (m)")
    axi = fig.add_subplot(grid[0, 1])
    axi.set_title("camera: /camera (after the last step)", fontsize=10)
    if camera is not None:
        axi.imshow(mpimg.imread(io.BytesIO(camera), format="png"))
    axi.axis("off")
    axp = fig.add_subplot(grid[1, 1])
    axp.set_title("belief: /belief.objects[:]{id==...}.p_dirty", fontsize=10)
    for oid, color in zip(PLOTTED_IDS, COLORS):
        pts = [(t, b[oid]) for t, b in belief if oid in b]
        if pts:
            axp.step([t for t, _ in pts], [p for _, p in pts], where="post", color=color, label=f"{oid} P(dirty)")
    axp.set_ylim(-0.02, 1.02)
    axp.set_xlabel("simulated time (s)")
    axp.legend(fontsize=7, loc="best")
    fig.suptitle(f"the dishbot Foxglove layout's panels, with the data of {session.name} (matplotlib, not Foxglove)",
                 fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m scripts.foxglove_layout", description=__doc__.split("\n\n")[0])
    parser.add_argument("--picture", metavar="SESSION", help="also draw the layout's panels from this session file")
    args = parser.parse_args(argv)
    LAYOUT.parent.mkdir(parents=True, exist_ok=True)
    LAYOUT.write_text(layout_text(), encoding="utf-8")
    print(f"wrote {LAYOUT.relative_to(ROOT)}")
    if args.picture:
        picture(Path(args.picture), PICTURE)
        print(f"wrote {PICTURE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
