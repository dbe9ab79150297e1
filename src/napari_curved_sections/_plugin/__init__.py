"""The napari side of the plugin: layer models, live links, the viewer console API.

Importing this package imports napari. The widgets (``napari_curved_sections._widgets``)
and the application (``napari_curved_sections._app``) are thin layers on
:mod:`.viewer_api`.
"""
