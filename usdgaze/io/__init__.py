"""File formats: model files here; tracker recordings and manifests as they arrive."""
