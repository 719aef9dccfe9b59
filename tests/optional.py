"""The one optional tool that tests skip without: OpenFOAM's interFoam.

A test that runs interFoam is skipped only where it is absent from PATH; with
``SLOSH_REQUIRE_OPENFOAM=1`` (set by ``.ci/run``) it runs anyway, so that a CI machine
without OpenFOAM fails those tests instead of skipping them.  Imported by name: pytest
puts this directory on sys.path."""
import os

import pytest

from comparisons.openfoam.tools import available

REASON = "OpenFOAM's interFoam is not on PATH (apt-get install -y openfoam)"


def openfoam_expected() -> bool:
    """True where the OpenFOAM tests must run: interFoam is on PATH, or CI requires it."""
    return available() or bool(os.environ.get("SLOSH_REQUIRE_OPENFOAM"))


requires_openfoam = pytest.mark.skipif(not openfoam_expected(), reason=REASON)


def skip_without_openfoam() -> None:
    """For fixtures: skip the tests that use this one where interFoam is not expected."""
    if not openfoam_expected():
        pytest.skip(REASON)
