"""benchmarks.confusion: an object alone, asked for every category."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from benchmarks.confusion import main


def test_one_object_asked_for_every_category(tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    assert main(["--categories", "pliers", "--scenes", "1", "--threads", "1", "--no-progress",
                 "--json", str(out), "--png", str(png)]) == 0
    result = json.loads(out.read_text())
    assert result["own_asked"] == 1 and result["absent_asked"] == 30
    row = result["per_category"]["pliers"]
    assert row["scenes"] == 1 and row["found"] in (0, 1)
    assert result["absent_accepted"] == sum(row["accepted"].values()) <= 30
    assert "pliers" not in row["accepted"]
    assert all(e["asked"] in row["accepted"] for e in row["examples"])
    assert json.loads(capsys.readouterr().out) == result
    image = cv2.imread(str(png))
    assert image is not None and image.shape[0] > 150 and image.shape[1] > 31 * 22


def test_unknown_category_is_refused(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--categories", "pliers,spoon"])
    assert "unknown ['spoon']" in capsys.readouterr().err
