//! Python bindings for `bracing` (placeholder until the Python issue lands).
