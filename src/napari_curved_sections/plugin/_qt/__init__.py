"""Raw Qt widgets of the plugin (the flat canvas, the measurement table)."""
