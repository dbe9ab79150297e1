"""Everything that imports napari, Qt or magicgui: the plugin's one home.

Data flow: the core (geometry → flatten → sampling → measure → io) computes; this package
only translates between it and napari —

- layer models and live links: :mod:`.metadata`, :mod:`.curves`
  (marker-curve layers), :mod:`.surfaces` (textured surfaces that follow their curves),
  :mod:`.flat` (flat views linked both ways to 3D), :mod:`.volume` (an Image layer as a
  sampling source), :mod:`.persistence` (sessions, npe2 reader/writer);
- the console API: :mod:`.viewer_api`, :mod:`.viewer_api_flat` (re-exported by
  :mod:`napari_curved_sections.napari_api`);
- docked widgets (npe2 ``widgets`` contributions): :mod:`.widgets`, :mod:`.flatten_widget`;
  raw Qt widgets in :mod:`._qt`; the demo application :mod:`.app`.
"""
