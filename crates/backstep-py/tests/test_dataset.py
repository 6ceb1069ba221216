"""Data sets from Python: the command line's file byte for byte, shards merged into the
whole set, the first sample against the kernel solver."""

import numpy as np
import pytest

import backstep

ARGS = dict(samples=23, n=6, seed=11, m_bar=2.5)


def test_shards_merge_into_the_whole_data_set_and_the_command_lines_file(tmp_path, cli):
    whole = backstep.dataset(**ARGS, out=tmp_path / "whole.safetensors")
    assert whole["m"].shape == (23, 4) and whole["alpha"].shape == (23, 28)
    assert whole["shard"] is None and whole["config"]["seed"] == 11
    parts = [backstep.dataset(**ARGS, shard=f"{i}/3", out=tmp_path / f"p{i}.safetensors")
             for i in range(3)]
    assert [p["first"] for p in parts] == [0, 7, 15] and parts[1]["shard"] == "1/3"
    np.testing.assert_array_equal(np.vstack([p["alpha"] for p in parts]), whole["alpha"])
    merged = backstep.merge_datasets([tmp_path / f"p{i}.safetensors" for i in (2, 0, 1)],
                                     out=tmp_path / "merged.safetensors")
    np.testing.assert_array_equal(merged["m"], whole["m"])
    # The merged set never replaces one of its shards.
    shard_bytes = (tmp_path / "p1.safetensors").read_bytes()
    with pytest.raises(Exception, match="is the input"):
        backstep.merge_datasets([tmp_path / f"p{i}.safetensors" for i in range(3)],
                                out=tmp_path / "p1.safetensors")
    assert (tmp_path / "p1.safetensors").read_bytes() == shard_bytes
    whole_bytes = (tmp_path / "whole.safetensors").read_bytes()
    assert (tmp_path / "merged.safetensors").read_bytes() == whole_bytes
    status, err = cli("dataset", "--samples", "23", "--n", "6", "--seed", "11", "--m-bar", "2.5",
                      "--out", str(tmp_path / "cli.safetensors"))
    assert status == 0, err
    assert (tmp_path / "cli.safetensors").read_bytes() == whole_bytes
    # Sample 0's kernels are the solver's for its m.
    k = backstep.kernels(m=list(whole["m"][0]), n=6, full=True)
    inside = ~np.isnan(k["alpha"])
    np.testing.assert_array_equal(whole["alpha"][0], k["alpha"][inside])
    np.testing.assert_array_equal(whole["x"], np.nonzero(inside)[0] / 6)


def test_bad_shards_raise_the_command_lines_message(tmp_path):
    with pytest.raises(ValueError, match="shard = 3/3: must be I/N with 0 ≤ I < N"):
        backstep.dataset(**ARGS, shard="3/3")
    for i in range(2):
        backstep.dataset(**ARGS, shard=f"{i}/4", out=tmp_path / f"p{i}.safetensors")
    with pytest.raises(ValueError, match="must be every shard"):
        backstep.merge_datasets([tmp_path / "p0.safetensors", tmp_path / "p1.safetensors"])
    with pytest.raises(OSError, match="I/O error on"):
        backstep.merge_datasets([tmp_path / "missing.safetensors"])
    with pytest.raises(ValueError, match="invalid configuration samples = 0"):
        backstep.dataset(samples=0)
