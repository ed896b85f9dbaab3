"""Messages in the user's terms for folders and keys that are almost right."""

from __future__ import annotations

from pathlib import Path

import pytest

from backsim.studies.case import CaseError
from backsim.studies.report import FolderError, read_folder


def test_a_folder_of_a_failed_run_says_it_holds_partial_results(tmp_path: Path) -> None:
    (tmp_path / "table1").mkdir()
    (tmp_path / "table1" / "partial_timeseries.csv").write_text("time [s]\n0\n", encoding="utf-8")
    with pytest.raises(FolderError) as info:
        read_folder(tmp_path)
    text = str(info.value)
    assert "partial results of a run that failed or was stopped" in text
    assert "table1/partial_timeseries.csv" in text


def test_a_suggestion_is_followed_by_a_sentence_not_a_semicolon() -> None:
    err = CaseError("case.toml", "variant", "no variant 'tabel2'; did you mean table2?", "a name")
    assert (
        str(err) == "case.toml: variant: no variant 'tabel2'; did you mean table2? Expected a name"
    )
    plain = CaseError("case.toml", "x", "got 3", "a string")
    assert str(plain) == "case.toml: x: got 3; expected a string"
