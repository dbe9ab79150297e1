"""Everything that imports napari, Qt or magicgui: the plugin's one home.

Data flow: the core (geometry → flatten → sampling → measure → io) computes; this package
only translates between it and napari —

- the state of a viewer: :mod:`.state` (:class:`~.state.ViewerState`, found by
  :func:`~.state.state_of`: everything the plugin keeps about one viewer);
- layer models and live links: :mod:`.metadata`, :mod:`.curves`
  (marker-curve layers), :mod:`.surfaces` (textured surfaces that follow their curves),
  the view family linked both ways to 3D (:mod:`.flat.linked`: flat views in :mod:`.flat`,
  straightened CPRs and cross-sections in :mod:`.vessel`), :mod:`.volume` (an Image layer
  as a sampling source), :mod:`.persistence` (sessions, npe2 reader/writer);
- the console API: :mod:`.viewer_api`, :mod:`.viewer_api_flat`, :mod:`.vessel` — thin
  functions over the state (re-exported by :mod:`napari_curved_sections.napari_api`);
- everything Qt in :mod:`._qt`: the one docked panel (:mod:`._qt.panel`, the npe2 ``widgets``
  contributions) and its magicgui forms, the flat canvas, toolbars, the measurement table,
  the dock layout, timers; the demo application :mod:`.app`.
"""
