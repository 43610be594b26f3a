"""One tiny simulated capture and the chain's logs, built once through the real CLI for the reliability tests.

Every run sets ``SOURCE_DATE_EPOCH`` (so provenance times are fixed), ``RADLOG_QUIET`` and a HOME of its own.
"""

from __future__ import annotations

import pytest
from _reliability import SIM_ARGS, SOLVE_ARGS, Chain, check


@pytest.fixture(scope="session")
def chain(tmp_path_factory: pytest.TempPathFactory) -> Chain:
    """Simulate the tiny capture and run ingest, rad, detect, match (+ table), solve (+ json, ROS YAML) on it."""
    root = tmp_path_factory.mktemp("reliability")
    home = root / "home"
    home.mkdir()
    c = Chain(
        root=root,
        home=home,
        cap=root / "cap",
        ingest=root / "ingest.mcap",
        rad=root / "rad.mcap",
        detect=root / "detect.mcap",
        match=root / "match.mcap",
        pairs=root / "pairs.parquet",
        solve=root / "solve.mcap",
        solve_json=root / "extrinsic.json",
        ros_yaml=root / "static_tf.yaml",
    )
    check(c.run("simulate", str(c.cap), *SIM_ARGS))
    check(c.run("ingest", str(c.cap), "-o", str(c.ingest)))
    check(c.run("rad", str(c.ingest), "-o", str(c.rad)))
    check(c.run("detect", str(c.rad), "-o", str(c.detect)))
    check(c.run("match", str(c.detect), "-o", str(c.match), "--table", str(c.pairs)))
    check(
        c.run(
            "solve", str(c.match), "-o", str(c.solve), "--json", str(c.solve_json),
            "--ros-yaml", str(c.ros_yaml), *SOLVE_ARGS,
        )
    )  # fmt: skip
    return c
