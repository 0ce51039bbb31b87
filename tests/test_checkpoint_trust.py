"""Issue 22, item 3: a checkpoint is trusted only after it is read. Each case damages a finished
checkpoint of three parts at a named place (a byte of a member's data, of its .npy header, of the
central directory's CRC field; a part truncated, swapped, copied from another run, linked; meta.json's
counts; another model), then resumes: a damaged middle part or meta.json is refused naming the file; a
damaged or missing last part is dropped with a warning and the run resumes from the part before it,
ending bit for bit where the uninterrupted run ends."""

from __future__ import annotations

import json
import logging
import shutil
import struct
import zipfile

import numpy as np
import pytest

import eelsim
from eelsim import runs as eruns
from eelsim.cli import main
from eelsim.io import checkpoints
from eelsim.io.npz import read_headers

DT, DURATION, CHUNK = 2**-7, 0.375, 0.125  # three parts of 16 steps


@pytest.fixture(scope="module")
def swim():
    model, gait = eelsim.paper_model(3), eelsim.TravellingWave()
    return model, gait, eelsim.simulate(model, gait, DURATION, DT)


def _checkpoint(path, swim):
    model, gait, _ = swim
    eruns.run_in_chunks(model, gait, DURATION, DT, path, chunk=CHUNK)
    assert checkpoints.Checkpoint.open(path).parts == 3
    return path


def _resume(path, swim, model=None):
    m, gait, _ = swim
    return eruns.simulate_in_chunks(model or m, gait, DURATION, DT, path, chunk=CHUNK, resume=True)


def _part(path, i):
    return path / f"part-{i:06d}.npz"


def _flip(file, offset):
    data = bytearray(file.read_bytes())
    data[offset] ^= 0x10
    file.write_bytes(bytes(data))


def _data_offset(file, member="head_position"):
    return read_headers(file)[member].data_offset + 5  # a byte of the array's data


def _header_offset(file, member="head_position"):
    return read_headers(file)[member].data_offset - 3  # inside the .npy header (its padding)


def _crc_offset(file):
    """The CRC-32 field of the first member's central-directory entry."""
    with zipfile.ZipFile(file) as zf:
        start = zf.start_dir
    data = file.read_bytes()
    at = data.index(b"PK\x01\x02", start)
    return at + 16


PLACES = {"array data": _data_offset, "npy header": _header_offset, "crc field": _crc_offset}


@pytest.mark.parametrize("place", PLACES)
def test_a_flipped_byte_in_a_middle_part_is_refused_naming_it(tmp_path, swim, place):
    ck = _checkpoint(tmp_path / "ck", swim)
    part = _part(ck, 2)
    _flip(part, PLACES[place](part))
    before = {p.name: p.read_bytes() for p in ck.iterdir()}
    with pytest.raises(ValueError, match=rf"{part}: is damaged \(member .*\.npy: Bad CRC-32"):
        _resume(ck, swim)
    with pytest.raises(ValueError, match=rf"{part}: is damaged"):
        eelsim.io.load_checkpoint(ck)  # reading it, too
    assert {p.name: p.read_bytes() for p in ck.iterdir()} == before  # refused: nothing changed


@pytest.mark.parametrize("place", [*PLACES, "truncated", "missing"])
def test_a_damaged_last_part_is_dropped_and_the_run_resumes_exactly(tmp_path, swim, place, caplog):
    ck = _checkpoint(tmp_path / "ck", swim)
    part = _part(ck, 3)
    if place == "truncated":
        part.write_bytes(part.read_bytes()[:-700])
    elif place == "missing":
        part.unlink()
    else:
        _flip(part, PLACES[place](part))
    with caplog.at_level(logging.WARNING, logger="eelsim.io.checkpoints"):
        resumed = _resume(ck, swim)
    assert any(str(part) in r.getMessage() and "resuming from the part before it" in r.getMessage()
               for r in caplog.records)
    for name, value in swim[2].series().items():
        np.testing.assert_array_equal(getattr(resumed, name), value, err_msg=name)
    assert checkpoints.Checkpoint.open(ck).parts == 3  # the dropped part computed again


def test_swapped_copied_and_linked_parts_are_refused(tmp_path, swim):
    ck = _checkpoint(tmp_path / "ck", swim)
    other = _checkpoint(tmp_path / "other", swim)  # the same swim, another run
    a, b = _part(ck, 1), _part(ck, 2)
    a.rename(tmp_path / "x"), b.rename(a), (tmp_path / "x").rename(b)
    with pytest.raises(ValueError, match=rf"{a}: is out of place: its index is 2, part 1 needs 1"):
        _resume(ck, swim)
    b.rename(tmp_path / "x"), a.rename(b), (tmp_path / "x").rename(a)  # back in order
    shutil.copy(_part(other, 2), b)
    with pytest.raises(ValueError, match=rf"{b}: belongs to another run \(run_id"):
        _resume(ck, swim)
    b.unlink()
    b.symlink_to(_part(other, 2))
    with pytest.raises(ValueError, match=rf"{b}: is not a regular file"):
        eelsim.io.load_checkpoint(ck)


@pytest.mark.parametrize("edit", [("steps", 200), ("steps", -200), ("samples", 1), ("last_crc", 1)])
def test_meta_counts_that_the_parts_do_not_add_up_to_are_refused(tmp_path, swim, edit):
    ck = _checkpoint(tmp_path / "ck", swim)
    meta = json.loads((ck / "meta.json").read_text())
    key, delta = edit
    meta[key] += delta
    (ck / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=rf"{ck / 'meta.json'}: says .* but its parts hold 48 steps, 49 samples"):
        _resume(ck, swim)


def test_another_model_or_an_older_checkpoint_is_refused(tmp_path, swim):
    ck = _checkpoint(tmp_path / "ck", swim)
    heavier = eelsim.paper_model(3, density=1100.0)
    with pytest.raises(ValueError, match=r"written by another run \(model_fingerprint = "):
        _resume(ck, swim, model=heavier)
    meta = json.loads((ck / "meta.json").read_text())
    (ck / "meta.json").write_text(json.dumps({**meta, "version": 2}))
    with pytest.raises(ValueError, match="version 2, expected 3; written by an older eelsim"):
        _resume(ck, swim)


def test_each_part_records_its_place_and_meta_only_the_last_crc(tmp_path, swim):
    ck = _checkpoint(tmp_path / "ck", swim)
    meta = json.loads((ck / "meta.json").read_text())
    recs = []
    for i in (1, 2, 3):
        h = read_headers(_part(ck, i))
        with zipfile.ZipFile(_part(ck, i)) as zf:
            crcs = {info.filename[:-4]: info.CRC for info in zf.infolist()}
        rec = json.loads(np.load(_part(ck, i))[checkpoints.PART_RECORD].tobytes())
        recs.append({**rec, "crc": checkpoints.part_crc(crcs)})
        assert rec["samples"] == h["time"].shape[0]
    assert [r["index"] for r in recs] == [1, 2, 3] and [r["start_step"] for r in recs] == [0, 16, 32]
    assert [r["previous_crc"] for r in recs] == [None, recs[0]["crc"], recs[1]["crc"]]
    assert meta["last_crc"] == recs[2]["crc"] and meta["steps"] == 48 and meta["samples"] == 49
    assert recs[0]["model_fingerprint"] == swim[0].fingerprint and recs[0]["eelsim_version"] == eelsim.__version__
    assert struct.calcsize("<I") == 4 and "crc" not in meta  # meta holds one CRC, however many parts


SMALL = ("[robot]\nn_modules = 3\n[simulation]\nduration = 0.25\n[output]\ncheckpoint_every = 0.125\n"
         "figures = false\n")


def test_a_finished_runs_interrupted_checkpoint_removal_is_recognised(tmp_path, capsys, monkeypatch):
    cfg, out = tmp_path / "c.toml", tmp_path / "run"
    cfg.write_text(SMALL)
    real = checkpoints.remove_checkpoint

    def killed(directory):  # meta.json goes first; the process dies before the parts
        (directory / checkpoints.META).unlink()
        raise KeyboardInterrupt

    monkeypatch.setattr("eelsim.runs.swim.remove_checkpoint", killed)
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 130  # interrupted
    monkeypatch.setattr("eelsim.runs.swim.remove_checkpoint", real)
    assert sorted(p.name for p in (out / "checkpoint").iterdir()) == ["part-000001.npz", "part-000002.npz"]
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--resume"]) == 0
    assert capsys.readouterr().out == f"{out}: the run is already finished (results.npz); nothing to resume\n"
    assert not (out / "checkpoint").exists() and eelsim.io.load_results(out / "results.npz").time.size == 51


def test_a_foreign_file_in_the_checkpoint_or_a_link_is_refused_before_the_run(tmp_path, capsys):
    cfg, out = tmp_path / "c.toml", tmp_path / "run"
    cfg.write_text(SMALL.replace("duration = 0.25", "duration = 0.5"))
    (out / "checkpoint").mkdir(parents=True)
    (out / "config.json").write_text(json.dumps({"eelsim_version": "x"}))
    (out / "checkpoint" / "weights.pt").write_text("mine")
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--force"]) == 2
    err = capsys.readouterr().err
    assert "holds files that are not an eelsim checkpoint's (weights.pt)" in err and "config.json" in {
        p.name for p in out.iterdir()}
    assert (out / "checkpoint" / "weights.pt").read_text() == "mine"
    shutil.rmtree(out / "checkpoint")
    outside = tmp_path / "outside"
    outside.mkdir()
    (out / "checkpoint").symlink_to(outside)
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--resume"]) == 2
    assert "checkpoint is a symbolic link" in capsys.readouterr().err and list(outside.iterdir()) == []


def test_a_damaged_meta_never_makes_good_parts_look_unlisted(tmp_path, swim):
    """meta.json's part count one lower (its other counts still the third part's): refused, and the third
    part, which would look written-but-unlisted, is not deleted."""
    ck = _checkpoint(tmp_path / "ck", swim)
    meta = json.loads((ck / "meta.json").read_text())
    (ck / "meta.json").write_text(json.dumps({**meta, "parts": 2}))
    before = sorted(p.name for p in ck.iterdir())
    with pytest.raises(ValueError, match=r"meta\.json: says 48 steps, 49 samples .* parts hold 32 steps, 33 samples"):
        _resume(ck, swim)
    assert sorted(p.name for p in ck.iterdir()) == before


def test_resume_of_a_finished_run_with_another_config_is_not_finished(tmp_path, capsys):
    cfg, out = tmp_path / "c.toml", tmp_path / "run"
    cfg.write_text(SMALL)
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["simulate", str(cfg), "--out", str(out), "--quiet", "--resume", "--duration", "0.5"]) == 2
    assert "has no checkpoint to continue, but holds a finished run" in capsys.readouterr().err
