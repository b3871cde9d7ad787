"""Test-wide setup: the continuum static starts are registered with the engine (``studies.starts``), as
the dersim command does, so scenes with ``[initial] shape = "static"`` build in every test."""

import studies.starts  # noqa: F401
