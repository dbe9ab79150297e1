"""Everything Qt of the plugin: the panel and its magicgui forms, the flat canvas, the
flat toolbar, the measurement table, the cross-section panel, dock layout, timers."""
