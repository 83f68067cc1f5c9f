"""The dashboard's state and task runner (importable and testable without a browser)."""
