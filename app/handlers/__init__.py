"""The controller's handlers, in groups with one job each.

:class:`~app.controller.Controller` is their union. :mod:`.base` holds what
every handler shares (an edit, then what depends on the document, the
autosave, one sync; how errors are shown); :mod:`.landmarks` places, moves and
reads landmarks; :mod:`.sessions` opens, saves and restores sessions;
:mod:`.jobs` runs the meshing worker. None of them imports the GUI toolkit or
:mod:`app.controller`.
"""
