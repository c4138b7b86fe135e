"""The one place the application calls ``mesher``.

The controller talks to a backend object with the methods below, so tests can
give it a small fake one and the GUI stays a thin layer over ``mesher``. Every
method may raise :class:`mesher.errors.MesherError` for bad input.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from .state import Document, Frame, LandmarkEntry, Settings

#: The demo case's files, by role.
DEMO_DIR = Path(__file__).resolve().parents[1] / "assets" / "demo"
DEMO_FILES = {"surface1": "face.stl", "surface2": "cup.stl"}
#: Session modes of the app's modes.
SESSION_MODES = {"landmarks": "tissue", "two_surfaces": "two-surfaces", "cfd": "cfd"}


class MesherBackend:
    """Adapter from the app's plain values to the ``mesher`` API."""

    def __init__(self):
        self._builder = None
        self._builder_key = None

    # --- inputs -------------------------------------------------------------
    def demo_surfaces(self) -> dict:
        """The built-in demo case: ``{"surface1": face, "surface2": cup}``.

        Read from the committed files ``assets/demo/*.stl`` so that a session
        of the demo can name its input files (and reading is faster than
        building them); made from the formulas when the files are absent.
        """
        if all((DEMO_DIR / name).is_file() for name in DEMO_FILES.values()):
            return {role: self.read_surface(DEMO_DIR / name) for role, name in DEMO_FILES.items()}
        from mesher.demo import demo_cup, demo_face

        return {"surface1": demo_face(), "surface2": demo_cup()}

    def read_surface(self, path, units: str = "mm"):
        """A surface file (its ``source`` is the absolute path, for sessions)."""
        from mesher.surface_io import read_surface

        return read_surface(Path(path).resolve(), units=units)

    def template_landmarks(self, template: str, table: str) -> tuple:
        """The template's landmarks, unplaced, with depths from ``table``."""
        from mesher.depth_tables import load_table, load_template

        depths = load_table(table)
        out = []
        for name, code, side in load_template(template).placements():
            depth, sd = _table_depth(depths, code)
            out.append(LandmarkEntry(name=name, code=code, side=side,
                                     depth_mm=5.0 if depth is None else depth, sd_mm=sd,
                                     source=table if depth is not None else "default"))
        return tuple(out)

    def table_depth(self, table: str, code: str):
        """(depth_mm, sd_mm) of a landmark code in a table, or (None, None)."""
        from mesher.depth_tables import load_table

        return _table_depth(load_table(table), code)

    # --- frame --------------------------------------------------------------
    def pca_frame(self, points: np.ndarray) -> Frame:
        from mesher.frame import pca_frame

        f = pca_frame(points)
        return Frame.from_arrays(f.origin, f.rotation, "pca")

    def frame_from_view(self, origin: np.ndarray, toward_viewer: np.ndarray) -> Frame:
        """A frame with its origin at ``origin`` and z toward the viewer."""
        from mesher.frame import frame_from_axis

        f = frame_from_axis(toward_viewer, origin)
        return Frame.from_arrays(f.origin, f.rotation, "pick")

    # --- computations -------------------------------------------------------
    def landmark_set(self, face, landmarks) -> object:
        """The placed landmarks as a ``mesher.landmarks.LandmarkSet`` on ``face``."""
        from mesher.landmarks import LandmarkSet, landmark_on_surface

        return LandmarkSet(tuple(
            landmark_on_surface(face, lm.name, lm.triangle, lm.barycentric, lm.depth_mm, code=lm.code,
                                sd_mm=lm.sd_mm, source=lm.source, side=lm.side)
            for lm in landmarks if lm.placed
        ))

    def on_surface(self, face, triangle: int, barycentric) -> tuple[int, tuple, tuple]:
        """(triangle, barycentric, point) as ``mesher.landmarks`` stores them:
        coordinates clipped to the triangle and renormalised, the point from
        its one formula, so a session round trip gives the same numbers."""
        from mesher.landmarks import landmark_on_surface

        lm = landmark_on_surface(face, "pick", triangle, barycentric, 0.0)
        return lm.triangle, tuple(map(float, lm.barycentric)), tuple(map(float, lm.position))

    def virtual_surface(self, face, document: Document):
        """The virtual surface of the placed landmarks.

        The interpolation weights depend only on the landmark positions, so a
        depth edit reuses the last builder (``mesher.virtual``'s own split).
        """
        landmarks = self.landmark_set(face, document.landmarks)
        return self._virtual_builder(face, document, landmarks).evaluate(landmarks.depths)

    def check_region(self, face, document: Document) -> None:
        """Raise the ParameterError of a painted region the layer cannot lie under
        (the virtual surface is not evaluated; the next one uses the region)."""
        self._virtual_builder(face, document, self.landmark_set(face, document.landmarks))

    def _virtual_builder(self, face, document: Document, landmarks):
        """The last VirtualSurfaceBuilder if it fits the face, landmark positions and
        settings (a new one otherwise), with the document's painted region."""
        from mesher.virtual import VirtualSurfaceBuilder

        s = document.settings.tissue
        key = (id(face), s.method, s.offset, s.region_margin())
        builder = self._builder
        if builder is None or self._builder_key != key or not builder.matches(landmarks):
            builder = VirtualSurfaceBuilder(face, landmarks, method=s.method, offset=s.offset,
                                            region_margin_mm=s.region_margin())
            self._builder, self._builder_key = builder, key
        builder.paint_region(*s.region_paint())  # the painted region alone costs no new interpolation
        return builder

    def brush_triangles(self, face, point, radius_mm: float, landmark_triangles, erase: bool):
        """(k,) int64: the face triangles a brush stroke paints (:func:`mesher.tissue_region.brush_triangles`)."""
        from mesher.tissue_region import brush_triangles

        return brush_triangles(face.points, face.triangles, point, radius_mm, landmark_triangles, erase)

    def mesh_settings(self, document: Document):
        """The mode's mesher settings (MeshSettings, TissueSettings or CfdSettings) in the document's frame."""
        frame = "input" if document.frame.is_identity() else _mesher_frame(document.frame)
        return document.settings.for_mode(document.mode).replace(frame=frame)

    def generate(self, document: Document, surfaces: dict, progress=None, cancel=None):
        """Mesh the document: two surfaces, the face and its landmarks, or the
        CFD stack of a head (surface 1) and a respirator (surface 2).

        Returns a ``mesher.pipeline.MeshResult``, ``mesher.tissue.TissueResult``
        or ``mesher.stack.StackResult`` (each with ``.mesh`` and ``.report``).
        """
        from mesher.pipeline import mesh_two_surfaces

        settings = self.mesh_settings(document)
        if document.mode == "landmarks":
            from mesher.tissue import mesh_tissue

            face = surfaces["surface1"]
            landmarks = self.landmark_set(face, document.landmarks)
            return _call(mesh_tissue, face, landmarks, settings, progress=progress, cancel=cancel)
        if document.mode == "cfd":
            from mesher.stack import mesh_cfd

            return mesh_cfd(surfaces["surface1"], surfaces["surface2"], settings, progress=progress, cancel=cancel)
        return mesh_two_surfaces(surfaces["surface1"], surfaces["surface2"], settings, progress=progress, cancel=cancel)

    def contact(self, document: Document, surfaces: dict, press_mm: float, folder):
        """Press surface 2 (a respirator placed on the face) onto the tissue layer
        of the face and its landmarks by ``press_mm``, with CalculiX; the files
        go to ``folder``. Returns a ``mesher.contact.study.ContactStudy``."""
        from mesher.contact.study import run_contact
        from mesher.settings import ContactSettings

        face, respirator = surfaces["surface1"], surfaces["surface2"]
        landmarks = self.landmark_set(face, document.landmarks)
        return run_contact(face, landmarks, respirator, self.mesh_settings(document), ContactSettings(press_mm=press_mm),
                           folder, inputs={"face": str(face.source), "respirator": str(respirator.source)})

    def quality(self, mesh, cancel=None) -> tuple[dict, dict | None]:
        """Per-cell metrics ``{name: (k,) float64}`` and
        ``mesher.quality_report.quality_report`` (both from the mesh's cached quality);
        ``cancel()`` True stops them between blocks (``mesher.stages.Cancelled``)."""
        from mesher.quality_report import quality_report
        from mesher.stages import StageClock

        checkpoint = StageClock(cancel=cancel).checkpoint
        return mesh.compute_quality(checkpoint).as_dict(), quality_report(mesh, checkpoint=checkpoint)

    def export_formats(self) -> list[tuple[str, str, tuple]]:
        """(name, description, extensions) of every registered mesh format."""
        from mesher.export import FORMATS, _load_all

        _load_all()
        return [(f.name, f.description, f.extensions) for f in FORMATS.values()]

    def export(self, mesh, path, fmt: str | None, sets) -> None:
        """Write ``mesh`` with only the face sets in ``sets``.

        With every set chosen the file is the one ``pentamesh`` writes for
        the same mesh, byte for byte (see :func:`with_face_sets`).
        """
        from mesher.export import write_mesh

        write_mesh(with_face_sets(mesh, sets), path, fmt)

    # --- landmark files -----------------------------------------------------
    def read_landmarks(self, path, face, document: Document) -> tuple:
        """Landmarks of a file as entries, placed on ``face``; depths from the table
        where the file has none."""
        from mesher.depth_tables import load_table, load_template
        from mesher.landmark_io import read_landmarks

        s = document.settings
        read = read_landmarks(path, face, table=load_table(s.table), template=load_template(s.template))
        return tuple(entry_from_landmark(lm) for lm in read)

    def write_landmarks(self, path, face, document: Document) -> None:
        from mesher.landmark_io import write_landmarks

        write_landmarks(self.landmark_set(face, document.landmarks), path)

    # --- sessions -----------------------------------------------------------
    def to_session(self, document: Document, surfaces: dict):
        """The document as a ``mesher.session.Session`` (inputs by file path).

        Raises
        ------
        MesherError
            A surface not read from a file, or (surface + landmarks mode) no
            landmark placed: ``mesher.session`` needs both.
        """
        from mesher.errors import ParameterError
        from mesher.session import cfd_session, tissue_session, two_surface_session

        roles = ("surface1",) if document.mode == "landmarks" else ("surface1", "surface2")
        for role in roles:
            if role not in surfaces:
                raise ParameterError(f"no {role} loaded; a {SESSION_MODES[document.mode]} session needs it")
            if not getattr(surfaces[role], "source", None) or not Path(surfaces[role].source).is_file():
                raise ParameterError(f"{role} ({surfaces[role].name}) was not read from a file; a session "
                                     "names its input files")
        s = document.settings
        face = surfaces["surface1"]
        landmarks = self.landmark_set(face, document.landmarks)
        if document.mode == "landmarks":
            return tissue_session(face.source, landmarks, self.mesh_settings(document), units=face.units,
                                  table=s.table)
        second = surfaces["surface2"]
        if document.mode == "cfd":
            if second.units != face.units:
                raise ParameterError(f"the head is read in {face.units} and the respirator in {second.units}; "
                                     "a CFD session holds one units for both files")
            session = cfd_session(face.source, second.source, self.mesh_settings(document), units=face.units)
            return dataclasses.replace(session, landmarks=landmarks if len(landmarks) else None, table=s.table)
        session = two_surface_session(face.source, second.source, self.mesh_settings(document),
                                      units=(face.units, second.units))
        # Landmarks placed before switching mode are kept (the pipeline ignores them).
        return dataclasses.replace(session, landmarks=landmarks if len(landmarks) else None, table=s.table)

    def app_block(self, session, document: Document, surfaces: dict, path, extra: dict | None = None) -> dict:
        """The session file's ``"app"`` block: what only the app uses.

        The app's mode and settings, the landmark order and the unplaced
        landmarks' depths, surfaces the mode does not mesh (the cup in
        surface + landmarks mode) and how the frame was set.
        ``mesher.session.load_session`` ignores it.
        """
        folder = Path(path).resolve().parent
        used = {item["path"] for item in session.inputs}
        others = {role: {"path": os.path.relpath(str(surface.source), folder), "units": surface.units}
                  for role, surface in surfaces.items()
                  if getattr(surface, "source", None) and str(surface.source) not in used}
        return {
            "mode": document.mode,
            "settings": document.settings.as_dict(),
            "frame_how": document.frame.how,
            "order": [lm.name for lm in document.landmarks],
            "unplaced": [dataclasses.asdict(lm) for lm in document.landmarks if not lm.placed],
            "surfaces": others,
            **(extra or {}),
        }

    def save_session(self, path, document: Document, surfaces: dict, extra: dict | None = None) -> None:
        """Write a session file (``mesher.session`` layout plus the app block), atomically."""
        from mesher.session import save_session

        session = self.to_session(document, surfaces)
        save_session(session, path, app=self.app_block(session, document, surfaces, path, extra))

    def load_session(self, path):
        """(document, surfaces, app block) from a session file.

        Any ``mesher.session`` file opens (one written by ``pentamesh`` too);
        the ``"app"`` block, when present, restores what only the app keeps.

        Raises
        ------
        MesherError
            Bad file, or an input file missing or changed since it was saved.
        """
        from mesher.session import load_session

        session = load_session(path, check_inputs=True)
        try:
            app = json.loads(Path(path).read_text(encoding="utf-8")).get("app") or {}
        except (OSError, ValueError):
            app = {}
        app = app if isinstance(app, dict) else {}
        return (*self.from_session(session, app, Path(path).resolve().parent), app)

    def from_session(self, session, app: dict | None = None, folder=None):
        """(Document, surfaces) of a ``mesher.session.Session``."""
        from mesher.errors import InputFileError, ParameterError

        app = app or {}
        if session.mode not in SESSION_MODES.values():
            raise ParameterError(f"a {session.mode} session is rebuilt with `pentamesh run`; the application opens "
                                 f"{' and '.join(SESSION_MODES.values())} sessions")
        roles = ("surface1",) if session.mode == "tissue" else ("surface1", "surface2")
        if len(session.inputs) > len(roles):
            raise ParameterError(f"this {session.mode} session has {len(session.inputs)} input files (an exterior "
                                 f"surface); the application holds {len(roles)}: rebuild it with `pentamesh run`")
        surfaces = {role: self.read_surface(item["path"], item["units"]) for role, item in zip(roles, session.inputs)}
        for role, item in (app.get("surfaces") or {}).items():
            path = Path(folder or ".") / item["path"]
            if role not in surfaces and role in ("surface1", "surface2") and path.is_file():
                surfaces[role] = self.read_surface(path, item.get("units", "mm"))
        mode = app.get("mode") if app.get("mode") in SESSION_MODES else \
            {v: k for k, v in SESSION_MODES.items()}[session.mode]
        settings = self._settings_from_session(session, app)
        try:
            landmarks = self._landmarks_from_session(session, app, settings)
        except (TypeError, KeyError) as exc:
            raise InputFileError(f"session app block: landmarks malformed ({exc})") from None
        frame = self._frame_from_session(session.frame, surfaces, app.get("frame_how"))
        return Document(mode=mode, landmarks=landmarks, settings=settings, frame=frame), surfaces

    def _settings_from_session(self, session, app: dict) -> Settings:
        """The app's settings: the app block's, with the session's mode's settings as the session says."""
        from mesher.session import session_settings

        base = Settings.from_dict(app.get("settings"))
        mode = {v: k for k, v in SESSION_MODES.items()}[session.mode]
        mesh_settings = session_settings(session.mode, session.settings).replace(frame="input")
        base = base.with_mode(mode, mesh_settings)
        return dataclasses.replace(base, table=session.table) if session.table else base

    def _landmarks_from_session(self, session, app: dict, settings: Settings) -> tuple:
        """The placed landmarks of the session, the unplaced ones of the app
        block (or of the template), in the saved order."""
        placed = {} if session.landmarks is None else {lm.name: entry_from_landmark(lm) for lm in session.landmarks}
        if "unplaced" in app:
            unplaced = {item["name"]: LandmarkEntry(**{**item, "barycentric": tuple(item["barycentric"]),
                                                       "point": tuple(item["point"])})
                        for item in app["unplaced"]}
        else:
            try:
                unplaced = {lm.name: lm for lm in self.template_landmarks(settings.template, settings.table)}
            except ImportError:
                unplaced = {}
        by_name = {**unplaced, **placed}
        order = [n for n in app.get("order", []) if n in by_name]
        order += [n for n in unplaced if n not in order] + [n for n in placed if n not in order]
        return tuple(by_name[n] for n in dict.fromkeys(order))

    def _frame_from_session(self, value, surfaces: dict, how: str | None) -> Frame:
        from mesher.frame import frame_from_axis
        from mesher.settings_json import frame_from_json

        frame = frame_from_json(value)
        if isinstance(frame, str):
            if frame == "pca":
                return self.pca_frame(np.vstack([s.points for s in surfaces.values()]))
            return Frame()
        if not hasattr(frame, "rotation"):
            frame = frame_from_axis(frame)
        return Frame.from_arrays(frame.origin, frame.rotation, how if how not in (None, "identity") else "session")


def with_face_sets(mesh, sets):
    """``mesh`` with only the face sets named in ``sets``, keeping the topology the mesher knew.

    Parameters
    ----------
    mesh : mesher.volume.VolumeMesh
    sets : iterable of str
        Names of the face sets to keep; names the mesh lacks are ignored.

    Returns
    -------
    mesher.volume.VolumeMesh
        ``mesh`` itself when it has no other sets. Otherwise a copy with the
        other sets left out, which keeps ``mesh``'s known face topology and
        wedge volumes (a recomputed topology would be sorted by node, and the
        exporters would number the faces in another order than the command
        line's).
    """
    chosen = set(sets)
    if chosen >= set(mesh.face_sets):
        return mesh
    keep = {name: faces for name, faces in mesh.face_sets.items() if name in chosen}
    kinds = {name: kind for name, kind in mesh.face_set_kinds.items() if name in keep}
    return dataclasses.replace(mesh, face_sets=keep, face_set_kinds=kinds)


def entry_from_landmark(lm) -> LandmarkEntry:
    """A placed :class:`LandmarkEntry` from a ``mesher.landmarks.Landmark``."""
    return LandmarkEntry(name=lm.name, code=lm.code, depth_mm=float(lm.depth_mm), sd_mm=lm.sd_mm,
                         source=lm.source, side=lm.side, triangle=int(lm.triangle),
                         barycentric=tuple(map(float, lm.barycentric)), point=tuple(map(float, lm.position)))


def _mesher_frame(frame: Frame):
    from mesher.frame import Frame as MesherFrame

    return MesherFrame(np.asarray(frame.origin), np.asarray(frame.rotation))


def _call(fn, *args, **kwargs):
    """Call ``fn`` with only the keyword arguments it accepts."""
    import inspect

    params = inspect.signature(fn).parameters
    if not any(p.kind == p.VAR_KEYWORD for p in params.values()):
        kwargs = {k: v for k, v in kwargs.items() if k in params}
    return fn(*args, **kwargs)


def _table_depth(table, code):
    """(depth_mm, sd_mm) of ``code`` in a DepthTable, or (None, None) if it has none."""
    if code not in table:
        return None, None
    depth, sd = table.depth(code)
    return float(depth), (None if sd is None else float(sd))
