"""The boundary-point optimal control problem (eqs. 41-47): statement, Hermite-Simpson transcription, IPOPT
driver, independent verification, and the solve-with-fallbacks entry point `solve_point`."""
