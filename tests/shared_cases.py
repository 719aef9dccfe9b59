"""Case data that several test modules build on (imported by name: pytest puts this
directory on sys.path)."""
import tomllib

from slosh.case import CASES_DIR


def baffled_spheric_roof() -> dict:
    """spheric10-roof's data with every baffle kind: a zero-thickness bottom plate and
    shelf (OpenFOAM's createBaffles makes them baffle0_* and baffle1_* wall patches) and
    a 30 mm roof plate (left out of the VOF mesh: its faces are part of ``walls``), under
    0.25 m of water, 2 cm VOF cells."""
    data = tomllib.loads((CASES_DIR / "spheric10-roof.toml").read_text())
    data["tank"]["baffles"] = [
        {"orientation": "bottom", "position": 0.3, "size": 0.15},
        {"orientation": "roof", "position": 0.6, "size": 0.1, "thickness": 0.03},
        {"orientation": "horizontal", "position": 0.2, "start": 0.65, "size": 0.25}]
    data["liquid"]["depth"] = 0.25
    data["vof"] = {"cell_size": 0.02}
    return data
