"""Protocol and file-format definitions, declared as data (no behaviour)."""
