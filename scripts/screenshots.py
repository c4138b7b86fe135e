"""Make the README's screenshots into docs/images/: the whole window (3D view,
3D landmark names and the side panel), grabbed from the X server.

    python scripts/screenshots.py          # starts its own Xvfb when DISPLAY is unset

1. demo_landmarks.png: the demo face with nine landmarks placed and named;
2. virtual_thickness.png: the virtual surface coloured by thickness, its legend;
3. cut_quality.png: the tissue mesh cut by the mid-sagittal (zoy) plane, seen
   from the side so the layers show, coloured by skewness, with the legend and
   the quality table (the paper's Fig. 11b).

Needs Xvfb (when DISPLAY is unset) and ImageMagick's ``import``. Look at the
images before committing them.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "docs" / "images"
sys.path.insert(0, str(REPO))  # this checkout's app and mesher, whatever is installed
from app import DEFAULT_SIZE  # noqa: E402

WIDTH, HEIGHT = DEFAULT_SIZE
#: Where the template's landmarks lie on the demo face, in xy (mm; +x is the
#: subject's left): placed by a ray straight down onto the surface.
PLACES_XY = {
    "Mid-supraglabella": (0, 62), "Glabella": (0, 50), "Nasion": (0, 38), "End of nasal": (0, 12),
    "Mid-philtrum": (0, -18), "Upper lip margin": (0, -27), "Lower lip margin": (0, -37),
    "Chin-lip fold": (0, -45), "Mental eminence": (0, -65),
    "Supraorbital L": (35, 47), "Supraorbital R": (-35, 47), "Suborbital L": (33, 22), "Suborbital R": (-33, 22),
    "Inferior malar L": (42, -10), "Inferior malar R": (-42, -10), "Gonion L": (55, -62), "Gonion R": (-55, -62),
}
#: Time for llvmpipe to draw a changed scene before a grab (s).
SETTLE_S = 2.0


def start_xvfb():
    """An Xvfb exactly the window's size (the window opens at its top left)."""
    if os.environ.get("DISPLAY"):
        return None
    from app.headless import start_xvfb as start

    proc, name = start(WIDTH, HEIGHT, first=180)
    os.environ["DISPLAY"] = name
    return proc


def main() -> int:
    xvfb = start_xvfb()
    try:
        return run()
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(10)


def run() -> int:
    import open3d.visualization.gui as gui

    from app.backend import MesherBackend
    from app.controller import Controller
    from app.picking import SurfacePicker
    from app.state import AppState
    from app.view.window import MainWindow

    OUT.mkdir(parents=True, exist_ok=True)
    app = gui.Application.instance
    app.initialize()
    ctl = Controller(AppState(), MesherBackend())
    win = MainWindow(ctl, WIDTH, HEIGHT)
    ctl.open_demo()
    face = ctl.state.face_slot().surface
    picker = SurfacePicker(face.points, face.triangles)
    failures = []

    def on_main(fn):
        """Run ``fn`` on the GUI thread and wait for it."""
        done = threading.Event()
        box = {}

        def run_it():
            try:
                box["value"] = fn()
            except Exception as exc:  # reported at the end; the loop must go on
                failures.append(repr(exc))
            done.set()

        app.post_to_main_thread(win.window, run_it)
        done.wait(120)
        return box.get("value")

    def shot(name, settle_s=SETTLE_S):
        on_main(lambda: (ctl.sync(), win.window.set_needs_layout(), win.scene.force_redraw()))
        time.sleep(settle_s)
        # A second redraw: the first after a new material may show the old frame.
        on_main(lambda: win.scene.force_redraw())
        time.sleep(1.0)
        subprocess.run(["import", "-window", "root", str(OUT / name)], check=True, timeout=60)
        print("wrote", OUT / name)

    def look(centre, eye_offset, up=(0.0, 1.0, 0.0)):
        centre = np.asarray(centre, float)
        win.scene.look_at(centre, centre + np.asarray(eye_offset, float), np.asarray(up, float))
        win.scene.center_of_rotation = centre

    def place_all():
        ctl.state.show_virtual = False
        names = [lm.name for lm in ctl.state.landmarks]
        for name, (x, y) in PLACES_XY.items():
            hit = picker.cast(np.array([[x, y, 500.0]]), np.array([[0, 0, -1.0]]))[0]
            ctl.select(names.index(name))
            ctl.place(hit)
        ctl.select(names.index("Glabella"))
        ctl.set_depth(9.0)

    def driver():
        try:
            time.sleep(2.0)
            on_main(place_all)
            on_main(lambda: look((0.0, -5.0, -20.0), (70.0, 20.0, 290.0)))
            shot("demo_landmarks.png")

            on_main(lambda: ctl.set_show("frame", False))
            on_main(lambda: ctl.set_show("virtual", True))
            on_main(lambda: look((0.0, -5.0, -25.0), (110.0, 20.0, 255.0)))
            shot("virtual_thickness.png", 4.0)

            on_main(ctl.generate)
            ctl.wait(300)
            time.sleep(1.0)

            def cut_view():
                state = ctl.state
                ctl.set_surface_view("surface1", visible=False)
                state.show_virtual = False
                for name in ("Landmarks", "History"):
                    win.panel.sections[name].set_is_open(False)
                ctl.set_colour_by("skewness")
                ctl.set_cut(0.5)  # keep x <= the middle: the cut face is the zoy plane
                # From +x, facing the cut, a little in front; close enough that the
                # 1 mm layers between nose and chin show.
                look((0.0, -22.0, -22.0), (95.0, 8.0, 32.0))

            on_main(cut_view)
            shot("cut_quality.png")
        finally:
            app.post_to_main_thread(win.window, app.quit)

    threading.Thread(target=driver, daemon=True).start()
    app.run()
    if failures:
        print("failed:", *failures, sep="\n  ")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
