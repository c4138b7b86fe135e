"""``pentamesh contact FACE LANDMARKS RESPIRATOR -o DIR --press MM | --force N``: the respirator on the face.

The paper's second application (Fig. 12): the tissue layer of the face is
meshed from the landmarks (as ``pentamesh tissue`` does, bone fixed), the
respirator's seal is cut from its file as placed (lifted to just touching if
it is inside the skin) and made a rigid body, and CalculiX presses it along -z
onto the skin (neo-Hookean tissue, surface-to-surface penalty contact,
nonlinear geometry). Written in DIR: ``contact.inp`` (the deck), ``ccx/``
(ccx's own files), ``pressure.vtu`` and ``pressure.png`` (the contact
pressure on the skin), ``summary.json`` (peak and mean pressure, contact area,
forces, ccx's time and increments) and, with ``--febio``, ``contact.feb``.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass

NAME = "contact"
HELP = "press a respirator onto the tissue layer of a face with CalculiX: contact pressure map"
ORDER = 25

#: ContactSettings fields with a flag of their own.
CONTACT_FLAGS = ("press_mm", "force_n", "youngs_kpa", "poisson", "penalty_mpa_per_mm", "crop_mm", "max_overlap_mm",
                 "contact_type")

#: Relative difference between the reaction and the integrated pressure beyond which the pressures are flagged.
BALANCE_TOLERANCE = 0.05

#: TissueSettings fields with a flag here.
TISSUE_FLAGS = ("grid_mm", "refine_mm", "method", "offset", "tissue_region", "region_margin_mm")


def add_arguments(parser) -> None:
    from ._common import add_layer_arguments, add_smoothing_arguments, add_threads_argument, add_units_arguments
    from ._settings_args import add_settings_arguments

    parser.add_argument("face", metavar="FACE", help="face surface (STL, OBJ, PLY, ...), +z anterior")
    parser.add_argument("landmarks", metavar="LANDMARKS", help="landmarks: .csv, .json, .mrk.json, .fcsv or .pp")
    parser.add_argument("respirator", metavar="RESPIRATOR", help="respirator surface placed on the face, same frame")
    parser.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the results (made if missing)")
    add_settings_arguments(parser.add_argument_group("load and contact"), "ContactSettings", CONTACT_FLAGS)
    tissue = parser.add_argument_group("tissue mesh")
    add_settings_arguments(tissue, "TissueSettings", TISSUE_FLAGS,
                           {"refine_mm": "cell size of the tissue under the respirator's seal; grid / refine must be "
                                         "2, 4, 8 ..."})
    tissue.add_argument("--table", default="ttable2023", metavar="NAME|FILE",
                        help="depth table for landmarks without a depth: ttable2023 (default), rhine1983 or a CSV file")
    add_layer_arguments(parser, "TissueSettings")
    add_smoothing_arguments(parser.add_argument_group("smoothing"), "TissueSettings")
    add_units_arguments(parser, "the surface files and of the landmark coordinates")
    add_threads_argument(parser)
    parser.add_argument("--febio", action="store_true", help="also write the model as FEBio input, contact.feb")
    parser.add_argument("--no-run", action="store_true", help="write the deck (and .feb) only; do not run ccx")


@dataclass(frozen=True)
class ContactRunSettings:
    """What decides a contact run: the load and contact, and the tissue mesh's settings."""

    contact: object  # ContactSettings
    tissue: object  # TissueSettings

    def as_dict(self) -> dict:
        return {"contact": self.contact.as_dict(), "tissue": self.tissue.as_dict()}


def settings_from_args(args) -> ContactRunSettings:
    """The contact and tissue settings of the command line (``pentamesh batch`` hashes them too).

    Raises
    ------
    ParameterError
        Both --press and --force.
    """
    from ..errors import ParameterError
    from ..settings import ContactSettings, TissueSettings
    from ._common import layer_changes
    from ._settings_args import changes_from_args

    changes = changes_from_args(ContactSettings, args, CONTACT_FLAGS)
    if "press_mm" in changes and "force_n" in changes:
        raise ParameterError("--press and --force given; expected one of them (a press depth or a force)")
    if "force_n" in changes:
        changes["press_mm"] = None
    return ContactRunSettings(ContactSettings(**changes), TissueSettings(**layer_changes(TissueSettings, args, TISSUE_FLAGS)))


def run(args) -> int:
    from pathlib import Path

    from ..contact.study import run_contact
    from ..depth_tables import load_table
    from ..errors import ExportError
    from ..landmark_io import read_landmarks
    from ..surface_io import read_surface
    from ._common import units_from_args

    both = settings_from_args(args)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out}: is a file; expected a folder for the results")
    if not out.parent.is_dir():
        raise ExportError(f"{out}: folder {out.parent} does not exist")
    units = units_from_args(args)
    face = read_surface(args.face, units=units)
    respirator = read_surface(args.respirator, units=units)
    table = load_table(args.table)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        landmarks = read_landmarks(args.landmarks, face, table=table, units=units)
        study = run_contact(face, landmarks, respirator, both.tissue, both.contact, out,
                            inputs={"face": str(args.face), "landmarks": str(args.landmarks),
                                    "respirator": str(args.respirator), "table": table.name},
                            febio=args.febio, solve=not args.no_run)
    model, report, solution = study.model, study.report, study.pressure_kpa
    for note in [str(w.message) for w in caught] + list(model.tissue.report["warnings"]):
        print(f"pentamesh: warning: {note}", file=sys.stderr)
    seal = model.seal.report
    print(f"tissue {model.mesh.n_cells} wedges, seal {seal['seal_triangles']} triangles "
          f"(lifted {seal['offset_mm']:.2f} mm to touch; {seal['folded_onto_skin']} deeper than "
          f"{seal['max_overlap_mm']:g} mm inside the skin folded onto it)")
    if solution is None:
        print(f"wrote {out / 'contact.inp'}" + (" and contact.feb" if args.febio else "") + "; ccx not run (--no-run)")
        return 0
    r, c = report["result"], report["ccx"]
    if r["contact_nodes"] == 0:
        print("pentamesh: warning: ccx found no contact: the seal did not reach the skin's faces (a seal strip narrower "
              "than the skin's elements can pass between their integration points); press deeper or refine --grid",
              file=sys.stderr)
    elif r["force_balance_error"] > BALANCE_TOLERANCE:
        print(f"pentamesh: warning: the pressure integrated over the skin gives {-r['contact_force_from_pressure_n'][2]:.4g} N "
              f"along -z against the respirator's reaction {r['press_force_n']:.4g} N "
              f"({r['force_balance_error']:.0%} off): the skin's nodal forces are not along its normals "
              f"({r['tangential_force_fraction']:.0%} along the skin); refine --grid or --refine", file=sys.stderr)
    print(f"press {r['press_depth_mm']:.3g} mm, force {r['press_force_n']:.4g} N: peak {r['peak_pressure_kpa']:.4g} kPa, "
          f"mean {r['mean_pressure_kpa']:.4g} kPa, contact area {r['contact_area_mm2']:.1f} mm^2; "
          f"ccx {c['seconds']:.1f} s, {c['increments']} increments, {c['iterations']} iterations")
    print(f"wrote contact.inp, pressure.vtu, pressure.png, summary.json in {out}")
    return 0

