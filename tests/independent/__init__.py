"""Test support: telemetry from simulators other than astrosins's own (DESIGN.md §8: validate on data
you did not generate). Not part of the package; Basilisk is a test-only dependency (the ``dev`` extra)."""
