"""The test suite: a package, so that shared helpers import by their full name
(``from tests.core.core_helpers import unit``)."""
