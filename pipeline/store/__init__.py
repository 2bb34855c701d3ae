"""The sweep's Zarr store: layout, compatibility, the writer, the journal, the lock, integrity checks."""
