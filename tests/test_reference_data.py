"""``benchctl.reference_data``: the carried sets are complete and unchanged, the others are
found through ``BENCHCTL_REFDATA`` or refused with the set's name, its licence and the fix
(issue 21: a plain clone runs the real-data tests of the sets it may carry)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from benchctl import reference_data as rd

CARRIED = ("uiuc-vol1", "rcbenchmark-1585-photofoil")
OUTSIDE = ("tyto-16x5.4", "enac-flight-a")


def test_the_four_sets_and_which_are_carried() -> None:
    assert set(rd.NAMES) == set(CARRIED) | set(OUTSIDE)
    assert [n for n in rd.NAMES if rd.carried(n)] == list(CARRIED)
    with pytest.raises(ValueError, match="unknown reference data set 'nope'"):
        rd.carried("nope")


@pytest.mark.parametrize("name", CARRIED)
def test_a_carried_set_is_the_packaged_copy_whatever_the_variable_says(
        name: str, monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(rd.ENV, raising=False)
    assert rd.path(name) == rd.PACKAGED / name
    monkeypatch.setenv(rd.ENV, str(tmp_path))
    assert rd.path(name) == rd.PACKAGED / name
    assert (rd.PACKAGED / name / "PROVENANCE.md").is_file()


@pytest.mark.parametrize("name", CARRIED)
def test_every_carried_file_matches_its_sha256sums(name: str) -> None:
    folder = rd.path(name)
    checked = rd.verify(name)
    listed = {p.name for p in folder.iterdir()} - {"PROVENANCE.md", "SHA256SUMS", "LICENSE"}
    assert sorted(checked) == sorted(listed)  # nothing carried that SHA256SUMS does not check
    assert len(checked) == {"uiuc-vol1": 67, "rcbenchmark-1585-photofoil": 1}[name]


def test_the_mit_notice_travels_with_the_rcbenchmark_copy() -> None:
    text = (rd.path("rcbenchmark-1585-photofoil") / "LICENSE").read_text()
    assert text.startswith("MIT License\n\nCopyright (c) 2022 ellandetang\n")
    assert "shall be included in all\ncopies or substantial portions" in text


@pytest.mark.parametrize("name", CARRIED)
def test_the_packaged_copy_is_the_shared_one_byte_for_byte(name: str, refdata: Path) -> None:
    shared = refdata / name
    if not shared.is_dir():
        pytest.skip(f"{shared} is missing")
    ours = rd.path(name)
    files = sorted(p.name for p in shared.iterdir())
    assert sorted(p.name for p in ours.iterdir() if p.name != "LICENSE") == files
    for f in files:
        assert (ours / f).read_bytes() == (shared / f).read_bytes(), f


@pytest.mark.parametrize("name", OUTSIDE)
def test_an_outside_set_without_the_variable_names_itself_its_licence_and_the_fix(
        name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(rd.ENV, raising=False)
    with pytest.raises(rd.ReferenceDataMissing) as e:
        rd.path(name)
    msg = str(e.value)
    assert msg.startswith(f"{name} is not in the project (no licence to redistribute): ")
    assert f"set {rd.ENV} to a folder holding it, e.g. ../shared/data" in msg
    assert f"{rd.ENV} is not set" in msg
    assert "\n" not in msg


def test_an_outside_set_is_found_where_the_variable_holds_it(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(rd.ENV, str(tmp_path))
    with pytest.raises(rd.ReferenceDataMissing, match=f"{rd.ENV}=.* has no tyto-16x5.4/"):
        rd.path("tyto-16x5.4")
    (tmp_path / "tyto-16x5.4").mkdir()
    assert rd.path("tyto-16x5.4") == tmp_path / "tyto-16x5.4"


def _copy(name: str, tmp_path: Path) -> Path:
    dst = tmp_path / name
    shutil.copytree(rd.path(name), dst)
    for p in [dst, *dst.iterdir()]:
        p.chmod(0o755 if p.is_dir() else 0o644)
    return dst


def test_a_tampered_copy_fails_verify_naming_the_file(tmp_path: Path) -> None:
    copy = _copy("uiuc-vol1", tmp_path)
    assert len(rd.verify("uiuc-vol1", copy)) == 67
    f = copy / "apce_10x7_pg0813_5018.txt"
    data = bytearray(f.read_bytes())
    data[40] ^= 0x01  # one bit of one number
    f.write_bytes(bytes(data))
    with pytest.raises(rd.ReferenceDataCorrupt, match="apce_10x7_pg0813_5018.txt: SHA-256"):
        rd.verify("uiuc-vol1", copy)


def test_a_missing_file_or_a_broken_sums_file_fails_verify(tmp_path: Path) -> None:
    copy = _copy("rcbenchmark-1585-photofoil", tmp_path)
    csv = copy / "StepsTestV2_2022-01-18_153833.csv"
    csv.unlink()
    with pytest.raises(rd.ReferenceDataCorrupt, match="StepsTestV2_2022-01-18_153833.csv: "
                                                      "rcbenchmark-1585-photofoil file missing"):
        rd.verify("rcbenchmark-1585-photofoil", copy)
    (copy / "SHA256SUMS").write_text("not a digest\n")
    with pytest.raises(rd.ReferenceDataCorrupt, match="SHA256SUMS line 1"):
        rd.verify("rcbenchmark-1585-photofoil", copy)
    (copy / "SHA256SUMS").write_text("")
    with pytest.raises(rd.ReferenceDataCorrupt, match="lists no file"):
        rd.verify("rcbenchmark-1585-photofoil", copy)
