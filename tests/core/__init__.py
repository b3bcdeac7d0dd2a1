"""Math-core tests and their shared strategies and oracles (core_helpers)."""
