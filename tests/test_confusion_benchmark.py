"""benchmarks.confusion: an object alone, asked for every category."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from benchmarks.confusion import main
from cgnet.commands import registry_aliases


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


def test_each_absent_category_asked_several_ways(tmp_path: Path, capsys) -> None:
    out = tmp_path / "c.json"
    assert main(["--categories", "screwdriver", "--scenes", "1", "--phrasings", "3",
                 "--threads", "1", "--no-progress", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["phrasings"] == 3 and result["absent_asked"] == 30
    assert result["absent_phrasings_asked"] == 90
    row = result["per_category"]["screwdriver"]
    phrased = row["phrasings_accepted"]
    assert set(phrased) == set(row["accepted"])  # a scene counts when some phrasing is
    assert all(row["accepted"][c] == 1 <= phrased[c] <= 3 for c in phrased)
    assert result["absent_phrasings_accepted"] == sum(phrased.values())
    assert result["cells_all_phrasings"] == sum(n == 3 for n in phrased.values())
    aliases = {a for names in registry_aliases().values() for a in names}
    assert all(a["alias"] in aliases and 0 < a["accepted"] <= a["asked"]
               for a in result["aliases_most_accepted"])
    # the first phrasing is the one --phrasings 1 asks: its scene answers the same
    assert main(["--categories", "screwdriver", "--scenes", "1", "--threads", "1",
                 "--no-progress", "--json", str(tmp_path / "one.json")]) == 0
    one = json.loads((tmp_path / "one.json").read_text())["per_category"]["screwdriver"]
    assert set(one["accepted"]) <= set(row["accepted"]) and one["found"] == row["found"]
    capsys.readouterr()


def test_unknown_category_is_refused(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["--categories", "pliers,spoon"])
    assert "unknown ['spoon']" in capsys.readouterr().err
