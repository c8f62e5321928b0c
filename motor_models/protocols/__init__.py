"""Wire protocols of real motor drivers as pure encode/decode functions (no I/O)."""
