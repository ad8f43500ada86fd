"""The example scene files in examples/ (the README's) load and render every view they are for."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples").glob("*.toml"))


def test_there_are_examples():
    assert EXAMPLES, "examples/*.toml is missing (the README's commands use them)"


@pytest.mark.usefixtures("gpu")
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_an_example_renders_its_views(path, tmp_path):
    """Each example renders in each renderer at a small size, exposed (not black or white), and
    its shadow debug views work (the shadows example has a shadowed sun, spot and point light)."""
    from click.testing import CliRunner
    from PIL import Image

    from prepass.cli import main

    run = CliRunner().invoke
    for args in (["--renderer", "lightprepass"], ["--renderer", "forward", "--msaa", "4"], ["--renderer", "deferred"],
                 ["--output", "cascades"], ["--output", "shadowatlas"]):
        out = tmp_path / "x.png"
        r = run(main, ["render", str(path), "--size", "160x90", *args, "-o", str(out)])
        assert r.exit_code == 0, (args, r.output)
        assert "nearly black" not in r.output
        img = np.asarray(Image.open(out).convert("RGB"), float)
        if "shadowatlas" in args:  # the atlas's used tiles (most of it is free)
            assert (img.max(-1) > 40).mean() > 0.02, args
        else:
            assert 20 < img.mean() < 235 and img.std() > 10, args
