"""Check renders and plots of gaze layers (the adapter to OpenImageIO)."""
